// The display frame of a stereo session from the eye images (mirrors compose() and anaglyph()
// in stimuli/stereo.py, which test it pixel for pixel). Eye images are code values in textures
// in GL's row order (row 0 at the bottom), as the display frame is.
//
// Compiled for one kind of composition (MODE, defined ahead of this text), so that a pixel
// reads one texel of one image wherever it can: on llvmpipe a texel fetch costs several times
// a constant colour, and a fetch whose image varies from pixel to pixel costs both images'.
//   MODE 0: one eye image translated into its region of the display (side by side, crossed,
//           top and bottom); the compositor draws each region with its own image and offset.
//   MODE 1: interleaved rows; MODE 2: interleaved columns (both images display-sized).
//   MODE 3: an anaglyph, each colour channel from its own image (CH_R, CH_G, CH_B: 1 where the
//           channel carries an eye, 0 for a black channel).

out vec4 out_color;

#if MODE == 0
uniform sampler2D u_image;
uniform ivec2 u_offset;  // the region's corner on the display: display pixel - offset = texel

void main() {
    float v = texelFetch(u_image, ivec2(gl_FragCoord.xy) - u_offset, 0).r;
    out_color = vec4(v, v, v, 1.0);
}

#elif MODE == 1 || MODE == 2
uniform sampler2D u_even;  // the image of row (column) 0, 2, 4, ...: the eye shown first
uniform sampler2D u_odd;
uniform int u_height;      // the display's height: rows are counted from the top

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
#if MODE == 1
    int k = u_height - 1 - p.y;
#else
    int k = p.x;
#endif
    float v;
    if ((k & 1) == 0) {
        v = texelFetch(u_even, p, 0).r;
    } else {
        v = texelFetch(u_odd, p, 0).r;
    }
    out_color = vec4(v, v, v, 1.0);
}

#elif MODE == 3
uniform sampler2D u_red;
uniform sampler2D u_green;
uniform sampler2D u_blue;

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    out_color = vec4(CH_R == 1 ? texelFetch(u_red, p, 0).r : 0.0,
                     CH_G == 1 ? texelFetch(u_green, p, 0).r : 0.0,
                     CH_B == 1 ? texelFetch(u_blue, p, 0).r : 0.0, 1.0);
}
#endif
