// The text page's grey levels (already display codes), top row first.

in vec2 v_uv;
uniform sampler2D u_image;
out vec4 out_color;
void main() { out_color = vec4(vec3(texture(u_image, vec2(v_uv.x, 1.0 - v_uv.y)).r), 1.0); }
