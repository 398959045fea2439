// Each segment's pixels covered over a 1 px anti-aliased edge, at the segment's code value.

flat in vec4 v_shape;
flat in vec2 v_style;
uniform vec2 u_size;        // the image's width and height, px
uniform vec2 u_origin;      // the image's pixel (0, 0) on the target (a stereo eye's region)
uniform ivec2 u_interleave; // 1 (2): only the rows (columns) of parity .y are this image's
out vec4 out_color;
void main() {
    // this pixel's centre in the image's pixels (y down), exactly: integer offsets
    vec2 frag = gl_FragCoord.xy - u_origin;
    vec2 p = vec2(frag.x, u_size.y - frag.y);
    if (u_interleave.x != 0 && ((int(u_interleave.x == 1 ? p.y : p.x) & 1) != u_interleave.y)) {
        discard;  // the other eye's row (column)
    }
    // distance from the centre to the segment, and coverage over a 1 px wide edge
    vec2 a = v_shape.xy, b = v_shape.zw;
    vec2 ab = b - a;
    float h = dot(ab, ab) > 0.0 ? clamp(dot(p - a, ab) / dot(ab, ab), 0.0, 1.0) : 0.0;
    float dist = length(p - (a + h * ab));
    float coverage = clamp(v_style.x + 0.5 - dist, 0.0, 1.0);
    if (coverage <= 0.0) discard;
    out_color = vec4(vec3(v_style.y), coverage);
}
