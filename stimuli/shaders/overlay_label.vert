// A small text label's rectangle, placed in image pixels (x right, y down from the top left).

in vec2 in_pos;
uniform vec2 u_size;  // the target in pixels
uniform vec4 u_rect;  // left, top, width, height (pixels)
out vec2 v_uv;
void main() {
    vec2 px = u_rect.xy + in_pos * u_rect.zw;
    v_uv = vec2(in_pos.x, 1.0 - in_pos.y);  // the image frag flips v: its first row on top
    gl_Position = vec4(px.x / u_size.x * 2.0 - 1.0, 1.0 - px.y / u_size.y * 2.0, 0.0, 1.0);
}
