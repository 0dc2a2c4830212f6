#version 330 core
// MISTAKE normal-inward: the face normal from derivatives points into the surface.
in vec3 vs_out_pos;
flat in vec3 vs_out_ppos;
in vec2 vs_out_tex0;

out vec4 fs_out_col;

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
uniform sampler2D texImage;

void main()
{
	vec3 normal = normalize(cross(dFdy(vs_out_pos), dFdx(vs_out_pos)));	// MISTAKE: the operands swapped, it points in
	vec3 pos = vs_out_ppos;

	vec3 ambient = La * Ka;
	vec3 toLight = light_dir != vec3(0) ? -normalize(light_dir) : normalize(light_pos - pos);
	float ndl = dot(toLight, normal);
	vec3 diffuse = Ld * Kd * clamp(ndl, 0.0, 1.0);
	vec3 specular = vec3(0);
	if (ndl > 0.0)
	{
		vec3 e = normalize(eye_pos - pos);
		vec3 r = reflect(-toLight, normal);
		specular = Ls * Ks * pow(clamp(dot(e, r), 0.0, 1.0), specular_power);
	}
	fs_out_col = vec4(ambient + diffuse + specular, 1) * texture(texImage, vs_out_tex0.st);
}
