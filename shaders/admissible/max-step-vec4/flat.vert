#version 330 core
// Admissible: per-vertex lighting with max() and a written-out reflection.
in vec3 vs_in_pos;
in vec3 vs_in_normal;
in vec2 vs_in_tex;

flat out vec4 light;
out vec2 uv;

uniform mat4 MVP;
uniform mat4 world;
uniform mat4 WorldIT;
uniform vec3 light_pos;
uniform vec3 light_dir;
uniform vec3 camera_pos;
uniform vec4 La, Ld, Ls;
uniform vec4 Ka, Kd, Ks;
uniform float specular_power;

void main()
{
	gl_Position = MVP * vec4(vs_in_pos, 1.0);
	vec3 wpos = vec3(world * vec4(vs_in_pos, 1.0));
	vec3 n = normalize(vec3(WorldIT * vec4(vs_in_normal, 0.0)));
	vec3 l = (length(light_dir) > 0.0) ? normalize(-light_dir) : normalize(light_pos - wpos);
	float cosTheta = dot(n, l);
	vec3 r = 2.0 * cosTheta * n - l;
	vec3 v = normalize(camera_pos - wpos);
	float spec = cosTheta > 0.0 ? pow(max(dot(v, r), 0.0), specular_power) : 0.0;
	light = La * Ka + Ld * Kd * max(cosTheta, 0.0) + Ls * Ks * spec;
	uv = vs_in_tex;
}
