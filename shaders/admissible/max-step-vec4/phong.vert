#version 330 core
// Admissible: the lab's vertex shader with other attribute names and WorldIT.
in vec3 vs_in_pos;
in vec3 vs_in_normal;
in vec2 vs_in_tex;

out vec3 wpos;
out vec3 wnorm;
out vec2 uv;

uniform mat4 MVP;
uniform mat4 world;
uniform mat4 WorldIT;

void main()
{
	gl_Position = MVP * vec4(vs_in_pos, 1.0);
	wpos = vec3(world * vec4(vs_in_pos, 1.0));
	wnorm = vec3(WorldIT * vec4(vs_in_normal, 0.0));
	uv = vs_in_tex;
}
