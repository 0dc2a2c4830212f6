#version 330 core
// MISTAKE gouraud-specular-power-per-fragment: dot(e, r) interpolated, its power taken in the fragment shader.

in vec3 vs_in_pos;
in vec3 vs_in_norm;
in vec2 vs_in_tex0;

out vec3 vs_out_light;
out vec2 vs_out_tex0;
out float vs_out_cosine;

uniform mat4 MVP;
uniform mat4 world;
uniform mat4 worldIT;

// The harness sets the uniform of the case's light and (0, 0, 0) for the other one.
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

void main()
{
	gl_Position = MVP * vec4(vs_in_pos, 1);
	vec3 pos = (world * vec4(vs_in_pos, 1)).xyz;
	vec3 normal = normalize((worldIT * vec4(vs_in_norm, 0)).xyz);

	vec3 ambient = La * Ka;

	vec3 toLight = light_dir != vec3(0) ? -normalize(light_dir) : normalize(light_pos - pos);
	float ndl = dot(toLight, normal);
	vec3 diffuse = Ld * Kd * clamp(ndl, 0.0f, 1.0f);

	vs_out_cosine = 0.0;
	if (ndl > 0.0)
	{
		vec3 e = normalize(eye_pos - pos);
		vec3 r = reflect(-toLight, normal);
		vs_out_cosine = clamp(dot(e, r), 0.0f, 1.0f);
	}

	vs_out_light = ambient + diffuse;
	vs_out_tex0 = vs_in_tex0;
}
