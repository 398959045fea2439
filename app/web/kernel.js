// The quadric kernel in the participant's browser: WebGL2, the fragment shader that
// quadprobe generated from its own kernel (stimuli/gl/webgl.py), the uniforms its engine
// computed at export. Nothing here computes geometry: this file compiles, sets and draws.
"use strict";

(function (root) {
  // The float precision a fragment shader gets for highp: mantissa bits, exponent range.
  function highpPrecision(gl) {
    const f = gl.getShaderPrecisionFormat(gl.FRAGMENT_SHADER, gl.HIGH_FLOAT);
    return { precision: f.precision, rangeMin: f.rangeMin, rangeMax: f.rangeMax };
  }

  // What this browser lacks for the kernel, as sentences for the participant and the data:
  // WebGL2, highp float as IEEE float32 (23 mantissa bits, exponents to 2^127), highp int of
  // 32 bits. An empty list: it can draw the stimuli exactly.
  function browserProblems(gl) {
    if (!gl) return ["this browser offers no WebGL2"];
    const problems = [];
    const f = gl.getShaderPrecisionFormat(gl.FRAGMENT_SHADER, gl.HIGH_FLOAT);
    if (f.precision < 23 || f.rangeMin < 127 || f.rangeMax < 127) {
      problems.push("its highp float has " + f.precision + " mantissa bits (range 2^" +
        f.rangeMax + "); the stimuli need IEEE float32 (23 bits, 2^127)");
    }
    const i = gl.getShaderPrecisionFormat(gl.FRAGMENT_SHADER, gl.HIGH_INT);
    if (i.rangeMin < 31 || i.rangeMax < 30) {
      problems.push("its highp int holds " + (i.rangeMax + 1) + " bits; the stimuli need 32");
    }
    return problems;
  }

  function compile(gl, type, source) {
    const shader = gl.createShader(type);
    gl.shaderSource(shader, source);
    gl.compileShader(shader);
    if (!gl.getShaderParameter(shader, gl.COMPILE_STATUS)) {
      const log = gl.getShaderInfoLog(shader);
      gl.deleteShader(shader);
      throw new Error("the kernel does not compile in this browser: " + log);
    }
    return shader;
  }

  function program(gl, vertexSource, fragmentSource) {
    const prog = gl.createProgram();
    gl.attachShader(prog, compile(gl, gl.VERTEX_SHADER, vertexSource));
    gl.attachShader(prog, compile(gl, gl.FRAGMENT_SHADER, fragmentSource));
    gl.linkProgram(prog);
    if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) {
      throw new Error("the kernel does not link in this browser: " + gl.getProgramInfoLog(prog));
    }
    return prog;
  }

  // Set the uniforms the engine computed: [{name, type, count, values}], matrices column-major
  // (as GL takes them), arrays element after element. A uniform the compiler removed is skipped.
  function setUniforms(gl, prog, uniforms) {
    gl.useProgram(prog);
    for (const u of uniforms) {
      const name = u.count > 1 || u.array ? u.name + "[0]" : u.name;
      const loc = gl.getUniformLocation(prog, name);
      if (loc === null) continue;
      const v = u.values;
      switch (u.type) {
        case "float": gl.uniform1fv(loc, new Float32Array(v)); break;
        case "vec2": gl.uniform2fv(loc, new Float32Array(v)); break;
        case "vec3": gl.uniform3fv(loc, new Float32Array(v)); break;
        case "vec4": gl.uniform4fv(loc, new Float32Array(v)); break;
        case "mat3": gl.uniformMatrix3fv(loc, false, new Float32Array(v)); break;
        case "int": gl.uniform1iv(loc, new Int32Array(v)); break;
        case "ivec2": gl.uniform2iv(loc, new Int32Array(v)); break;
        case "uint": gl.uniform1uiv(loc, new Uint32Array(v)); break;
        case "sampler2D": gl.uniform1i(loc, v[0]); break;
        default: throw new Error("uniform " + u.name + ": type " + u.type + " is not set here");
      }
    }
  }

  // Draw the G-buffer of a scene (its program compiled with OUTPUT_GBUFFER) over width x height
  // pixels and read it back: per pixel, 4 words of out0 (t, 0, surface word, luminance bits)
  // and 4 of out1 (the normal's bits), rows from the bottom as GL reads them.
  function drawGBuffer(gl, prog, width, height) {
    const fbo = gl.createFramebuffer();
    gl.bindFramebuffer(gl.FRAMEBUFFER, fbo);
    const textures = [0, 1].map((k) => {
      const tex = gl.createTexture();
      gl.bindTexture(gl.TEXTURE_2D, tex);
      gl.texStorage2D(gl.TEXTURE_2D, 1, gl.RGBA32UI, width, height);
      gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0 + k, gl.TEXTURE_2D, tex, 0);
      return tex;
    });
    gl.drawBuffers([gl.COLOR_ATTACHMENT0, gl.COLOR_ATTACHMENT1]);
    if (gl.checkFramebufferStatus(gl.FRAMEBUFFER) !== gl.FRAMEBUFFER_COMPLETE) {
      throw new Error("this browser cannot draw into 32-bit integer targets");
    }
    gl.viewport(0, 0, width, height);
    gl.clearBufferuiv(gl.COLOR, 0, new Uint32Array(4));
    gl.clearBufferuiv(gl.COLOR, 1, new Uint32Array(4));
    gl.useProgram(prog);
    gl.drawArrays(gl.TRIANGLES, 0, 3);
    const words = [0, 1].map((k) => {
      gl.readBuffer(gl.COLOR_ATTACHMENT0 + k);
      const out = new Uint32Array(width * height * 4);
      gl.readPixels(0, 0, width, height, gl.RGBA_INTEGER, gl.UNSIGNED_INT, out);
      return out;
    });
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    textures.forEach((t) => gl.deleteTexture(t));
    gl.deleteFramebuffer(fbo);
    return words;
  }

  // Compare a drawn G-buffer with the engine's values at sampled pixels: samples are
  // [x, y, surface, t, nx, ny, nz] with x, y the pixel (column, row from the top) and surface
  // -1 for a miss. Returns the largest relative depth error, the largest normal error (deg),
  // the pixels whose hit or surface differs, and the sample count.
  function compareSamples(words, width, height, samples) {
    const f32 = [new Float32Array(words[0].buffer), new Float32Array(words[1].buffer)];
    let depth = 0, normal = 0, wrong = 0;
    for (const [x, y, surface, t, nx, ny, nz] of samples) {
      const i = ((height - 1 - y) * width + x) * 4;
      const got = (words[0][i + 2] & 0x7fffffff) - 1;
      if (got !== surface) { wrong += 1; continue; }
      if (surface < 0) continue;
      depth = Math.max(depth, Math.abs(f32[0][i] - t) / Math.abs(t));
      const gx = f32[1][i], gy = f32[1][i + 1], gz = f32[1][i + 2];
      const dot = (gx * nx + gy * ny + gz * nz) /
        (Math.hypot(gx, gy, gz) * Math.hypot(nx, ny, nz));
      normal = Math.max(normal, Math.acos(Math.min(1, Math.max(-1, dot))) * 180 / Math.PI);
    }
    return { depth, normal, wrong, samples: samples.length };
  }

  // Draw the design's image u_scale times its size: set after setUniforms (which sets the
  // design's u_screen); width, height: the target's size in its pixels.
  function setScale(gl, prog, scale, width, height) {
    gl.useProgram(prog);
    gl.uniform1f(gl.getUniformLocation(prog, "u_scale"), scale);
    gl.uniform2f(gl.getUniformLocation(prog, "u_screen"), width, height);
  }

  // -- the participant's geometry ------------------------------------------------------------
  // A bank card (ISO/IEC 7810 ID-1) is 85.60 x 53.98 mm; the blind spot lies 13.5 degrees
  // from fixation, temporally (Li, Joo, Yeatman & Reinecke 2020, the "virtual chinrest").
  const CARD_MM = [85.6, 53.98];
  const BLIND_SPOT_DEG = 13.5;

  // Device pixels per mm from the width (CSS px) of a rectangle sized to the card.
  function cardPixelsPerMm(cardWidthCss, devicePixelRatio) {
    return (cardWidthCss * devicePixelRatio) / CARD_MM[0];
  }

  // The viewing distance (mm) from the dot's offsets (device px) from fixation where it
  // vanished, each a measurement: their mean over tan(13.5 deg), with the spread.
  function blindSpotDistance(offsetsDevice, devicePxPerMm) {
    const mm = offsetsDevice.map((o) => o / devicePxPerMm / Math.tan((BLIND_SPOT_DEG * Math.PI) / 180));
    const mean = mm.reduce((a, b) => a + b, 0) / mm.length;
    const sd = Math.sqrt(mm.reduce((a, b) => a + (b - mean) * (b - mean), 0) / Math.max(1, mm.length - 1));
    return { distanceMm: mean, sdMm: sd, n: mm.length };
  }

  // The scale that makes the design's perspective exact for this eye: the design's camera has
  // its eye z_p design pixels from the screen; this eye is distance * pixels-per-mm device
  // pixels from it; the image drawn that many times larger is seen at the design's angles.
  function stimulusScale(zpDesignPx, devicePxPerMm, distanceMm) {
    return (distanceMm * devicePxPerMm) / zpDesignPx;
  }

  root.QuadprobeKernel = {
    highpPrecision, browserProblems, program, setUniforms, setScale, drawGBuffer,
    compareSamples, cardPixelsPerMm, blindSpotDistance, stimulusScale, CARD_MM, BLIND_SPOT_DEG,
  };
})(typeof window !== "undefined" ? window : globalThis);
