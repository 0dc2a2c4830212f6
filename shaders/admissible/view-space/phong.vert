#version 330 core
// Admissible: everything in camera (view) space; a rigid change of frame.
in vec3 vs_in_pos;
in vec3 vs_in_norm;
in vec2 vs_in_tex0;

out vec3 p_view;
out vec3 n_view;
out vec2 vs_out_tex0;

uniform mat4 proj;
uniform mat4 view;
uniform mat4 world;

void main()
{
	mat4 modelView = view * world;
	vec4 p = modelView * vec4(vs_in_pos, 1);
	gl_Position = proj * p;
	p_view = p.xyz;
	n_view = transpose(inverse(mat3(modelView))) * vs_in_norm;
	vs_out_tex0 = vs_in_tex0;
}
