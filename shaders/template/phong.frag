#version 330 core
// The lab's starting point: TODO ambient, diffuse and specular light.

in vec3 vs_out_pos;
in vec3 vs_out_norm;
in vec2 vs_out_tex0;

out vec4 fs_out_col;

uniform vec3 light_pos;
uniform vec3 light_dir;
uniform vec3 eye_pos;

uniform vec3 La;
uniform vec3 Ld;
uniform vec3 Ls;
uniform vec3 Ka;
uniform vec3 Kd;
uniform vec3 Ks;
uniform float specular_power;

uniform sampler2D texImage;

void main()
{
	fs_out_col = texture(texImage, vs_out_tex0.st);
}
