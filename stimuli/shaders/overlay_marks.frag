// Each segment's pixels covered over a 1 px anti-aliased edge, at the segment's code value.

in vec2 v_pos;
flat in vec4 v_shape;
flat in vec2 v_style;
out vec4 out_color;
void main() {
    // distance from this pixel's centre to the segment, and coverage over a 1 px wide edge
    vec2 a = v_shape.xy, b = v_shape.zw, p = v_pos;
    vec2 ab = b - a;
    float h = dot(ab, ab) > 0.0 ? clamp(dot(p - a, ab) / dot(ab, ab), 0.0, 1.0) : 0.0;
    float dist = length(p - (a + h * ab));
    float coverage = clamp(v_style.x + 0.5 - dist, 0.0, 1.0);
    if (coverage <= 0.0) discard;
    out_color = vec4(vec3(v_style.y), coverage);
}
