#version 330 core
// MISTAKE gouraud-flat-qualifier: the lighting varying is declared flat, so each triangle takes its last vertex's colour.

flat in vec3 vs_out_light;
in vec2 vs_out_tex0;

out vec4 fs_out_col;

uniform sampler2D texImage;

void main()
{
	fs_out_col = vec4(vs_out_light, 1) * texture(texImage, vs_out_tex0.st);
}
