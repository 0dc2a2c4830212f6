#version 330 core
// MISTAKE normal-inverse-not-transposed: the normal goes through inverse(world), not its transpose:
// right for a scale alone, a rotation turns the normal the other way.

in vec3 vs_in_pos;
in vec3 vs_in_norm;
in vec2 vs_in_tex0;

out vec3 vs_out_pos;
out vec3 vs_out_norm;
out vec2 vs_out_tex0;

uniform mat4 MVP;
uniform mat4 world;
uniform mat4 worldIT;

void main()
{
	gl_Position = MVP * vec4(vs_in_pos, 1);
	vs_out_pos = (world * vec4(vs_in_pos, 1)).xyz;
	vs_out_norm = inverse(mat3(world)) * vs_in_norm;
	vs_out_tex0 = vs_in_tex0;
}
