#version 330 core
// MISTAKE gouraud-specular-power-per-fragment: dot(e, r) interpolated, its power taken in the fragment shader.

in vec3 vs_out_light;
in vec2 vs_out_tex0;
in float vs_out_cosine;

out vec4 fs_out_col;

uniform sampler2D texImage;
uniform vec3 Ls;
uniform vec3 Ks;
uniform float specular_power;

void main()
{
	vec3 specular = Ls * Ks * pow(vs_out_cosine, specular_power);
	fs_out_col = vec4(vs_out_light + specular, 1) * texture(texImage, vs_out_tex0.st);
}
