#version 330 core
// MISTAKE vectors-normalized-per-vertex: toLight and toEye normalised per vertex, then interpolated.

in vec3 vs_in_pos;
in vec3 vs_in_norm;
in vec2 vs_in_tex0;

out vec3 vs_out_pos;
out vec3 vs_out_norm;
out vec2 vs_out_tex0;
out vec3 vs_out_toLight;
out vec3 vs_out_toEye;
uniform vec3 light_pos;
uniform vec3 light_dir;
uniform vec3 eye_pos;

uniform mat4 MVP;
uniform mat4 world;
uniform mat4 worldIT;

void main()
{
	gl_Position = MVP * vec4(vs_in_pos, 1);
	vs_out_pos = (world * vec4(vs_in_pos, 1)).xyz;
	vs_out_norm = (worldIT * vec4(vs_in_norm, 0)).xyz;	// w = 0: a normal is a direction
	vs_out_tex0 = vs_in_tex0;
	vs_out_toLight = light_dir != vec3(0) ? -normalize(light_dir) : normalize(light_pos - vs_out_pos);	// the mistake: unit vectors per vertex
	vs_out_toEye = normalize(eye_pos - vs_out_pos);
}
