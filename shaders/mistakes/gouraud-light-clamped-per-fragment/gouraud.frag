#version 330 core
// MISTAKE gouraud-light-clamped-per-fragment: the interpolated lighting is clamped to 1 before the texture multiplies it.

in vec3 vs_out_light;
in vec2 vs_out_tex0;

out vec4 fs_out_col;

uniform sampler2D texImage;

void main()
{
	fs_out_col = vec4(min(vs_out_light, vec3(1.0)), 1) * texture(texImage, vs_out_tex0.st);
}
