// Segments and discs of the session overlay (probe dot, gauge), in image pixels (y down): each
// shape's box, whose pixels the fragment shader covers by their distance to the shape.

in vec2 in_pos;       // image pixels, y down
in vec4 in_shape;     // segment: x0, y0, x1, y1 (a disc has x0 = x1, y0 = y1)
in vec2 in_style;     // half width (px), code value (0..1)
flat out vec4 v_shape;
flat out vec2 v_style;
uniform vec2 u_size;
void main() {
    v_shape = in_shape;
    v_style = in_style;
    gl_Position = vec4(in_pos.x / u_size.x * 2.0 - 1.0, 1.0 - in_pos.y / u_size.y * 2.0, 0.0, 1.0);
}
