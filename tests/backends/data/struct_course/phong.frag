#version 330 core
out vec4 FragColor;

struct Material {
    vec3 ambient;
    vec3 diffuse;
    vec3 specular;
    float shininess;
};

struct Light {
    vec3 position;
    vec3 direction;  // the direction the light travels; (0, 0, 0) for a point light
    vec3 ambient;
    vec3 diffuse;
    vec3 specular;
};

in vec3 FragPos;
in vec3 Normal;
in vec2 TexCoord;

uniform vec3 viewPos;
uniform Material material;
uniform Light light;
uniform sampler2D diffuseMap;

void main()
{
    vec3 norm = normalize(Normal);
    vec3 lightDir = light.direction != vec3(0.0) ? normalize(-light.direction)
                                                 : normalize(light.position - FragPos);
    vec3 ambient = light.ambient * material.ambient;
    float diff = max(dot(norm, lightDir), 0.0);
    vec3 diffuse = light.diffuse * (diff * material.diffuse);
    vec3 specular = vec3(0.0);
    if (dot(norm, lightDir) > 0.0) {
        vec3 viewDir = normalize(viewPos - FragPos);
        vec3 reflectDir = reflect(-lightDir, norm);
        float spec = pow(max(dot(viewDir, reflectDir), 0.0), material.shininess);
        specular = light.specular * (spec * material.specular);
    }
    FragColor = vec4(ambient + diffuse + specular, 1.0) * texture(diffuseMap, TexCoord);
}
