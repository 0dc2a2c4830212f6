#version 330 core
// Admissible: toLight and toEye computed in the vertex shader, unnormalised (they are
// affine in the position, so interpolating them is exact), and normalised per pixel.
in vec3 vs_in_pos;
in vec3 vs_in_norm;
in vec2 vs_in_tex0;

out vec3 toLightV;
out vec3 toEyeV;
out vec3 normalV;
out vec2 texV;

uniform mat4 MVP;
uniform mat4 world;
uniform mat4 worldIT;
uniform vec3 light_pos;
uniform vec3 light_dir;
uniform vec3 eye;

void main()
{
	gl_Position = MVP * vec4(vs_in_pos, 1);
	vec3 pos = (world * vec4(vs_in_pos, 1)).xyz;
	toLightV = light_dir != vec3(0) ? -light_dir : light_pos - pos;
	toEyeV = eye - pos;
	normalV = (worldIT * vec4(vs_in_norm, 0)).xyz;
	texV = vs_in_tex0;
}
