#version 330 core
// Admissible: max() instead of clamp(), the reflection written out, vec4 colours,
// step() instead of an if, camera_pos instead of eye_pos.
in vec3 wpos;
in vec3 wnorm;
in vec2 uv;

out vec4 fs_out_col;

uniform vec3 light_pos;
uniform vec3 light_dir;
uniform vec3 camera_pos;
uniform vec4 La, Ld, Ls;
uniform vec4 Ka, Kd, Ks;
uniform float specular_power;
uniform sampler2D texImage;

void main()
{
	vec3 n = normalize(wnorm);
	vec3 l = (length(light_dir) > 0.0) ? normalize(-light_dir) : normalize(light_pos - wpos);
	float cosTheta = dot(n, l);
	vec3 r = 2.0 * cosTheta * n - l;                 // reflect(-l, n) written out
	vec3 v = normalize(camera_pos - wpos);
	float spec = pow(max(dot(v, r), 0.0), specular_power) * step(0.0, cosTheta) * float(cosTheta != 0.0);
	vec4 light = La * Ka + Ld * Kd * max(cosTheta, 0.0) + Ls * Ks * spec;
	fs_out_col = vec4(light.rgb, 1.0) * texture(texImage, uv);
}
