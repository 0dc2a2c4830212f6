#version 330 core
// Admissible: written the way the lab's own code writes it: vec4 colours
// (vec4 ambient = La * Ka;) with default values in the declarations (the harness
// overrides them), vec4 light and eye positions, and a colour output under another
// name (the harness binds the only vec4 output and warns).

in vec3 vs_out_pos;
in vec3 vs_out_norm;
in vec2 vs_out_tex0;

out vec4 fragColor;

uniform vec4 light_pos = vec4( 0, 5, 5, 1 );
uniform vec4 light_dir;
uniform vec4 eye_pos;

uniform vec4 La = vec4(0.1f, 0.1f, 0.1f, 1);
uniform vec4 Ld = vec4(0.6f, 0.6f, 0.6f, 1), Ls = vec4(0.9f, 0.9f, 0.9f, 1);
uniform vec4 Ka = vec4(1.0f, 1.0f, 1.0f, 1);
uniform vec4 Kd = vec4(0.8f, 0.5f, 0.3f, 1);
uniform vec4 Ks = vec4(0.5f, 0.9f, 0.5f, 1);
uniform float specular_power = 32;

uniform sampler2D texImage;

void main()
{
	vec4 ambient = La * Ka;

	vec3 normal = normalize(vs_out_norm);
	vec3 toLight = (light_dir.xyz != vec3(0)) ? normalize(-light_dir.xyz) : normalize(light_pos.xyz - vs_out_pos);
	float di = clamp( dot( toLight, normal), 0.0f, 1.0f );
	vec4 diffuse = Ld*Kd*di;

	vec4 specular = vec4(0);
	if (di > 0.0f)
	{
		vec3 e = normalize( eye_pos.xyz - vs_out_pos );
		vec3 r = reflect( -toLight, normal );
		float si = pow( clamp( dot(e, r), 0.0f, 1.0f ), specular_power );
		specular = Ls*Ks*si;
	}

	fragColor = vec4((ambient + diffuse + specular).rgb, 1) * texture(texImage, vs_out_tex0.st);
}
