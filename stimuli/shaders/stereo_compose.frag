// The display frame of a stereo session from the two eye images (mirrors compose() in
// stimuli/stereo.py, which tests it pixel for pixel). Eye images are code values in textures
// whose row 0 is the bottom (GL's order); rows here are counted from the top, as in compose().

uniform sampler2D u_left;
uniform sampler2D u_right;
uniform sampler2D u_blue;  // an anaglyph's third channel image (u_left: red, u_right: green)
uniform int u_mode;      // 0 side by side, 1 crossed, 2 top and bottom, 3 rows, 4 columns,
                         // 5 anaglyph (each channel's own code image, or 0 where u_channels is 0)
uniform ivec3 u_channels;
uniform int u_first;     // 0: the left eye first (top half, row or column 0), 1: the right eye
uniform ivec2 u_display; // the display's width and height, px
uniform ivec2 u_eye;     // each eye image's width and height, px
uniform float u_fill;    // the background's code value, where no eye image reaches
out vec4 out_color;

float code_at(int eye, ivec2 xy_top_down) {
    ivec2 texel = ivec2(xy_top_down.x, u_eye.y - 1 - xy_top_down.y);
    return eye == 0 ? texelFetch(u_left, texel, 0).r : texelFetch(u_right, texel, 0).r;
}

void main() {
    if (u_mode == 5) {  // the images are display-sized and in GL's row order: no flip
        ivec2 p = ivec2(gl_FragCoord.xy);
        out_color = vec4(u_channels.r == 1 ? texelFetch(u_left, p, 0).r : 0.0,
                         u_channels.g == 1 ? texelFetch(u_right, p, 0).r : 0.0,
                         u_channels.b == 1 ? texelFetch(u_blue, p, 0).r : 0.0, 1.0);
        return;
    }
    int x = int(gl_FragCoord.x);
    int row = u_display.y - 1 - int(gl_FragCoord.y);  // counted from the top
    int a = u_first;      // the eye shown first
    int b = 1 - u_first;
    float v = u_fill;
    if (u_mode == 0 || u_mode == 1) {
        int lhs = u_mode == 0 ? 0 : 1;
        if (x < u_eye.x) v = code_at(lhs, ivec2(x, row));
        else if (x < 2 * u_eye.x) v = code_at(1 - lhs, ivec2(x - u_eye.x, row));
    } else if (u_mode == 2) {
        if (row < u_eye.y) v = code_at(a, ivec2(x, row));
        else if (row < 2 * u_eye.y) v = code_at(b, ivec2(x, row - u_eye.y));
    } else if (u_mode == 3) {
        v = code_at((row % 2 == 0) ? a : b, ivec2(x, row));
    } else {
        v = code_at((x % 2 == 0) ? a : b, ivec2(x, row));
    }
    out_color = vec4(v, v, v, 1.0);
}
