// The renderer's floor: one constant colour over the same rectangle the kernel draws, so
// that the cost of a fragment that does nothing can be subtracted or divided out (bench).
uniform float u_level;
out vec4 out_color;

void main() {
    out_color = vec4(u_level, u_level, u_level, 1.0);
}
