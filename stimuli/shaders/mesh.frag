// Tessellated-mesh baseline: interpolated exact normals, Lambert shading, or a G-buffer.

in vec3 v_pos;
in vec3 v_normal;
uniform vec3 u_light;
uniform float u_ambient;
uniform float u_intensity;
uniform float u_albedo;
uniform float u_zp;
#if OUTPUT_GBUFFER
layout(location = 0) out vec4 out0;  // t, hit flag, luminance
layout(location = 1) out vec4 out1;  // normal
#else
layout(location = 0) out vec4 out_color;
#endif
void main() {
    // the visible side: triangles are wound along the gradient, and in this left-handed eye
    // frame those whose gradient side faces the eye are clockwise on screen, which the
    // drawing declares front-facing
    vec3 n = normalize(gl_FrontFacing ? v_normal : -v_normal);
    float lum = clamp(u_albedo * (u_ambient + u_intensity * max(dot(n, u_light), 0.0)), 0.0, 1.0);
#if OUTPUT_GBUFFER
    out0 = vec4(v_pos.z / u_zp, 1.0, lum, 0.0);
    out1 = vec4(n, 0.0);
#else
    out_color = vec4(lum, lum, lum, 1.0);
#endif
}
