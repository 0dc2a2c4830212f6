#version 330 core
// MISTAKE point-light-always: The point light's diffuse and specular light are added whatever the light.
// Phong shading, fragment stage (the lab's solution): the whole model per pixel.

in vec3 vs_out_pos;
in vec3 vs_out_norm;
in vec2 vs_out_tex0;

out vec4 fs_out_col;

// The harness sets the uniform of the case's light and (0, 0, 0) for the other one.
uniform vec3 light_pos;		// point light position
uniform vec3 light_dir;		// directional light: the direction the light travels
uniform vec3 eye_pos;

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
	// ambient
	vec3 ambient = La * Ka;

	// diffuse
	vec3 normal = normalize(vs_out_norm);	// interpolation shortens the normal
	vec3 toLight = light_dir != vec3(0) ? -normalize(light_dir) : normalize(light_pos - vs_out_pos);
	float ndl = dot(toLight, normal);
	float di = clamp(ndl, 0.0f, 1.0f);
	vec3 diffuse = Ld * Kd * di;

	// specular, only where the light is in front of the surface
	vec3 specular = vec3(0);
	if (ndl > 0.0)
	{
		vec3 e = normalize(eye_pos - vs_out_pos);
		vec3 r = reflect(-toLight, normal);
		float si = pow(clamp(dot(e, r), 0.0f, 1.0f), specular_power);
		specular = Ls * Ks * si;
	}

	// the point light's terms too, whatever the light (light_pos is (0, 0, 0) under a directional light)
	if (light_dir != vec3(0))
	{
		vec3 toPoint = normalize(light_pos - vs_out_pos);
		float ndp = dot(toPoint, normal);
		diffuse += Ld * Kd * clamp(ndp, 0.0f, 1.0f);
		if (ndp > 0.0)
			specular += Ls * Ks * pow(clamp(dot(normalize(eye_pos - vs_out_pos), reflect(-toPoint, normal)), 0.0f, 1.0f), specular_power);
	}

	fs_out_col = vec4(ambient + diffuse + specular, 1) * texture(texImage, vs_out_tex0.st);
}
