#version 330 core
// MISTAKE normal-inward: flat shading with screen-space derivatives (shaders/admissible/flat-normal-from-derivatives),
// whose fragment shader crosses dFdy by dFdx: the face normal points into the surface.

in vec3 vs_in_pos;
in vec3 vs_in_norm;
in vec2 vs_in_tex0;

out vec3 vs_out_pos;		// smooth: its derivatives give the face's plane
flat out vec3 vs_out_ppos;	// the provoking vertex's world position
out vec2 vs_out_tex0;

uniform mat4 MVP;
uniform mat4 world;

void main()
{
	gl_Position = MVP * vec4(vs_in_pos, 1);
	vs_out_pos = (world * vec4(vs_in_pos, 1)).xyz;
	vs_out_ppos = vs_out_pos;
	vs_out_tex0 = vs_in_tex0;
}
