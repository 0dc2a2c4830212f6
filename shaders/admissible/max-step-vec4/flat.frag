#version 330 core
flat in vec4 light;
in vec2 uv;
out vec4 fs_out_col;
uniform sampler2D texImage;
void main() { fs_out_col = vec4(light.rgb, 1.0) * texture(texImage, uv); }
