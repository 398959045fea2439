// Tessellated-mesh baseline: eye-frame vertices projected with the ray caster's camera.

in vec3 in_pos;
in vec3 in_normal;
uniform vec3 u_camera;  // cx, cy, z_p
uniform vec2 u_screen;  // W, H
uniform vec2 u_depth;   // near and far eye-frame z of the mesh
out vec3 v_pos;
out vec3 v_normal;
void main() {
    v_pos = in_pos;
    v_normal = in_normal;
    float z = in_pos.z;
    // image point px = cx + x z_p / z, py = cy - y z_p / z, as clip coordinates with w = z
    float xc = (2.0 * u_camera.x / u_screen.x - 1.0) * z + 2.0 * u_camera.z * in_pos.x / u_screen.x;
    float yc = (1.0 - 2.0 * u_camera.y / u_screen.y) * z + 2.0 * u_camera.z * in_pos.y / u_screen.y;
    float n = u_depth.x, f = u_depth.y;
    gl_Position = vec4(xc, yc, ((f + n) * z - 2.0 * f * n) / (f - n), z);
}
