#version 330 core
// Admissible: the model evaluated in view space (the eye is at the origin).
in vec3 p_view;
in vec3 n_view;
in vec2 vs_out_tex0;

out vec4 fs_out_col;

uniform mat4 view;
uniform vec3 light_pos;
uniform vec3 light_dir;
uniform vec3 La, Ld, Ls, Ka, Kd, Ks;
uniform float specular_power;
uniform sampler2D texImage;

void main()
{
	vec3 n = normalize(n_view);
	vec3 l = light_dir != vec3(0)
		? -normalize(mat3(view) * light_dir)
		: normalize((view * vec4(light_pos, 1)).xyz - p_view);
	float ndl = dot(n, l);
	vec3 colour = La * Ka + Ld * Kd * clamp(ndl, 0.0, 1.0);
	if (ndl > 0.0)
		colour += Ls * Ks * pow(clamp(dot(normalize(-p_view), reflect(-l, n)), 0.0, 1.0), specular_power);
	fs_out_col = vec4(colour, 1) * texture(texImage, vs_out_tex0);
}
