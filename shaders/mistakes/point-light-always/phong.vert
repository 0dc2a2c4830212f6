#version 330 core
// Phong shading, vertex stage (the lab's solution): hand the world-space position,
// normal and texture coordinate to the rasteriser, which interpolates them.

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
	vs_out_norm = (worldIT * vec4(vs_in_norm, 0)).xyz;	// w = 0: a normal is a direction
	vs_out_tex0 = vs_in_tex0;
}
