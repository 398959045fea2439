// The output formatter: a frame composed in drive values (float32, 0..1 of the DAC's range,
// the calibration already applied by the kernel's final step) is rounded to the output's
// levels and packed into the framebuffer's bytes as the device reads them. Mirrors
// stimuli/output.py (OutputFormat.encode). The header defines:
//   OUTPUT_KIND     1 rgb10, 2 pseudo_gray, 3 mono++/m16, 4 color++/c48, 5 bits++,
//                   6 videoswitcher (the kinds of stimuli.output.KIND)
//   LEVELS          N: levels 0..N (stimuli.output.top_level)
//   COLUMNS_AVERAGE 1: a color++ pair shows the mean of its two columns, 0: its even one's

uniform sampler2D u_drive;      // the frame in drive values (its red channel)
uniform ivec2 u_drive_origin;   // the window pixel (GL: rows up) of the drive image's texel 0
uniform int u_screen_x0;        // the window's left edge on the screen (color++ pairs columns)
uniform uint u_blue_to_red;     // the VideoSwitcher's ratio
uniform sampler2D u_clut;       // bits++: 256 texels of the CLUT's (R, G, B), whole 16-bit values
uniform int u_tlock_row;        // bits++: the window row (GL: rows up) of the T-Lock line

out vec4 out_color;

// q = floor(v N + 1/2) after clamping (NaN and negatives: 0; 1 and above: N), in integers from
// the float's bits: v = m 2^(e - 150), m < 2^24, so v N = m N 2^-s, s = 150 - e >= 24, and
// with m split in 12-bit halves every product fits 32 bits. Exact for every float32 v.
uint quantize(float v, uint n) {
    uint bits = floatBitsToUint(v);
    if ((bits & 0x80000000u) != 0u || bits > 0x7f800000u) {
        return 0u;  // negative (-0 and -inf too) or NaN
    }
    if (bits >= 0x3f800000u) {
        return n;  // 1 and above, +inf
    }
    uint e = bits >> 23;
    uint s = 150u - e;
    if (e == 0u || s > 40u) {
        return 0u;  // v N < 2^-1: v below 2^-17 rounds to 0 for every N < 2^16
    }
    uint m = (bits & 0x7fffffu) | 0x800000u;
    uint a = (m >> 12) * n + (((m & 0xfffu) * n) >> 12);
    return (a + (1u << (s - 13u))) >> (s - 12u);
}

vec3 bytes(uvec3 b) {
    return vec3(b) / 255.0;
}

#if OUTPUT_KIND == 5
const uvec3 UNLOCK[8] = uvec3[8](uvec3(36u, 106u, 133u), uvec3(63u, 136u, 163u),
                                 uvec3(8u, 19u, 138u), uvec3(211u, 25u, 46u),
                                 uvec3(3u, 115u, 164u), uvec3(112u, 68u, 9u),
                                 uvec3(56u, 41u, 49u), uvec3(34u, 159u, 208u));

// Pixel x of the T-Lock line: the unlock code, 4 zero pixels, then each CLUT entry as a
// high-byte and a low-byte pixel; black past its 524 pixels
uvec3 tlock(int x) {
    if (x < 8) {
        return UNLOCK[x];
    }
    if (x < 12 || x >= 524) {
        return uvec3(0u);
    }
    uvec3 entry = uvec3(texelFetch(u_clut, ivec2((x - 12) >> 1, 0), 0).rgb);
    return ((x - 12) & 1) == 0 ? entry >> 8u : entry & 255u;
}
#endif

float drive_at(ivec2 t) {
    ivec2 size = textureSize(u_drive, 0);
    return texelFetch(u_drive, clamp(t, ivec2(0), size - 1), 0).r;
}

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
#if OUTPUT_KIND == 5
    if (p.y == u_tlock_row) {
        out_color = vec4(bytes(tlock(p.x)), 1.0);
        return;
    }
#endif
    ivec2 t = p - u_drive_origin;
#if OUTPUT_KIND == 4
    // a pair of screen columns is one pixel: the even column its high bytes, the odd its low
    int odd = (p.x + u_screen_x0) & 1;
    float v = drive_at(ivec2(t.x - odd, t.y));
#if COLUMNS_AVERAGE
    v = (v + drive_at(ivec2(t.x - odd + 1, t.y))) * 0.5;
#endif
    uint q = quantize(v, uint(LEVELS));
    out_color = vec4(bytes(uvec3(odd == 0 ? q >> 8u : q & 255u)), 1.0);
#else
    uint q = quantize(drive_at(t), uint(LEVELS));
#if OUTPUT_KIND == 1
    out_color = vec4(vec3(float(q) / 1023.0), 1.0);
#elif OUTPUT_KIND == 2
    // seven steps between two grey levels: +1 on none, B, R, R+B, G, G+B, R+G
    uint base = q / 7u;
    uint step = q - 7u * base;
    uvec3 boost = uvec3(step == 2u || step == 3u || step == 6u ? 1u : 0u,
                        step >= 4u ? 1u : 0u,
                        step == 1u || step == 3u || step == 5u ? 1u : 0u);
    out_color = vec4(bytes(uvec3(base) + boost), 1.0);
#elif OUTPUT_KIND == 3
    out_color = vec4(bytes(uvec3(q >> 8u, q & 255u, 0u)), 1.0);
#elif OUTPUT_KIND == 5
    out_color = vec4(bytes(uvec3(q)), 1.0);
#elif OUTPUT_KIND == 6
    uint blue = min(255u, q / u_blue_to_red);
    out_color = vec4(bytes(uvec3(q - u_blue_to_red * blue, 0u, blue)), 1.0);
#else
#error "OUTPUT_KIND: 1 to 6"
#endif
#endif
}
