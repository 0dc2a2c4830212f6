#version 330 core
in vec3 toLightV;
in vec3 toEyeV;
in vec3 normalV;
in vec2 texV;

out vec4 fs_out_col;

uniform vec3 La;
uniform vec3 Ld;
uniform vec3 Ls;
uniform vec3 Ka;
uniform vec3 Kd;
uniform vec3 Ks;
uniform float specular_power;
uniform sampler2D texImage;

void main()
{
	vec3 n = normalize(normalV);
	vec3 l = normalize(toLightV);
	float di = max(dot(l, n), 0.0);
	float si = 0.0;
	if (di > 0.0)
		si = pow(clamp(dot(normalize(toEyeV), reflect(-l, n)), 0.0, 1.0), specular_power);
	fs_out_col = vec4(La * Ka + Ld * Kd * di + Ls * Ks * si, 1) * texture(texImage, texV);
}
