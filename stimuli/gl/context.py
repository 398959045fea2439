"""OpenGL contexts: a pyglet window's, or a headless one through EGL or OSMesa.

Headless use tries EGL first (Mesa's surfaceless platform needs no display), then OSMesa, and
says which it got. Both give the same llvmpipe renderer on a machine without a GPU; on a lab
machine EGL reaches the GPU driver.
"""

from __future__ import annotations

import ctypes
import ctypes.util
from dataclasses import dataclass
from typing import Any, Literal

import moderngl

Backend = Literal["egl", "osmesa"]

#: OpenGL 4.5 core: fp64 arithmetic (GL_ARB_gpu_shader_fp64 is core since 4.0) and `precise`.
REQUIRED_GL = 450

# OSMesa constants (GL/osmesa.h)
_OSMESA_FORMAT = 0x22
_OSMESA_RGBA = 0x1908
_OSMESA_DEPTH_BITS = 0x30
_OSMESA_STENCIL_BITS = 0x31
_OSMESA_PROFILE = 0x33
_OSMESA_CORE_PROFILE = 0x34
_OSMESA_CONTEXT_MAJOR_VERSION = 0x36
_OSMESA_CONTEXT_MINOR_VERSION = 0x37
_GL_UNSIGNED_BYTE = 0x1401

PACKAGE_HINT: dict[str, str] = {
    "egl": "libegl1 libegl-mesa0 libgl1-mesa-dri",
    "osmesa": "libosmesa6",
}


class ContextError(RuntimeError):
    """No OpenGL context of the required kind and version could be made."""


@dataclass
class GLContext:
    """A moderngl context and where it came from."""

    ctx: moderngl.Context
    backend: str
    _keepalive: Any = None
    renderer: str = ""

    def __post_init__(self) -> None:
        # read while the new context is current: e.g. 'llvmpipe (LLVM 15.0.6, 256 bits);
        # OpenGL 4.5 (Core Profile) Mesa 22.3.6'
        info = self.ctx.info
        self.renderer = f"{info['GL_RENDERER']}; OpenGL {info['GL_VERSION']}"

    def release(self) -> None:
        """Release the context and whatever keeps it alive."""
        self.ctx.release()
        if self._keepalive is not None:
            self._keepalive.release()
            self._keepalive = None


class _OSMesaLoader:
    """A moderngl loader over an OSMesa context: function addresses from OSMesaGetProcAddress."""

    def __init__(self, width: int = 16, height: int = 16) -> None:
        name = ctypes.util.find_library("OSMesa") or "libOSMesa.so.8"
        try:
            self._lib = ctypes.CDLL(name)
        except OSError as exc:
            raise ContextError(f"OSMesa: cannot load {name} ({exc})") from None
        lib = self._lib
        lib.OSMesaCreateContextAttribs.restype = ctypes.c_void_p
        lib.OSMesaCreateContextAttribs.argtypes = [ctypes.POINTER(ctypes.c_int), ctypes.c_void_p]
        lib.OSMesaMakeCurrent.restype = ctypes.c_ubyte
        lib.OSMesaMakeCurrent.argtypes = [
            ctypes.c_void_p,
            ctypes.c_void_p,
            ctypes.c_uint,
            ctypes.c_int,
            ctypes.c_int,
        ]
        lib.OSMesaGetProcAddress.restype = ctypes.c_void_p
        lib.OSMesaGetProcAddress.argtypes = [ctypes.c_char_p]
        lib.OSMesaDestroyContext.argtypes = [ctypes.c_void_p]
        attribs = [
            _OSMESA_FORMAT, _OSMESA_RGBA, _OSMESA_DEPTH_BITS, 24, _OSMESA_STENCIL_BITS, 8,
            _OSMESA_PROFILE, _OSMESA_CORE_PROFILE,
            _OSMESA_CONTEXT_MAJOR_VERSION, REQUIRED_GL // 100,
            _OSMESA_CONTEXT_MINOR_VERSION, (REQUIRED_GL // 10) % 10, 0,
        ]  # fmt: skip
        arr = (ctypes.c_int * len(attribs))(*attribs)
        self._ctx = lib.OSMesaCreateContextAttribs(arr, None)
        if not self._ctx:
            raise ContextError("OSMesa: cannot create an OpenGL 4.5 core context")
        # rendering goes to framebuffer objects; the window buffer only has to exist
        self._buffer = (ctypes.c_ubyte * (width * height * 4))()
        if not lib.OSMesaMakeCurrent(self._ctx, self._buffer, _GL_UNSIGNED_BYTE, width, height):
            lib.OSMesaDestroyContext(self._ctx)
            raise ContextError("OSMesa: cannot make the context current")

    def load_opengl_function(self, name: str) -> int:
        return int(self._lib.OSMesaGetProcAddress(name.encode()) or 0)

    def __enter__(self) -> None:
        self._lib.OSMesaMakeCurrent(self._ctx, self._buffer, _GL_UNSIGNED_BYTE, 16, 16)

    def __exit__(self, *args: object) -> None:
        return None

    def release(self) -> None:
        if self._ctx:
            self._lib.OSMesaDestroyContext(self._ctx)
            self._ctx = None


def _egl_context() -> GLContext:
    try:
        # glcontext's backend keyword; moderngl's stubs type **settings as dicts
        settings: dict[str, Any] = {"backend": "egl"}
        ctx = moderngl.create_context(standalone=True, require=REQUIRED_GL, **settings)
    except Exception as exc:  # glcontext raises plain Exceptions with the EGL error text
        raise ContextError(f"EGL: {exc}") from None
    return GLContext(ctx, "egl")


def _osmesa_context() -> GLContext:
    loader = _OSMesaLoader()
    try:
        moderngl.init_context(loader=loader)
        ctx = moderngl.get_context()
    except Exception as exc:
        loader.release()
        raise ContextError(f"OSMesa: {exc}") from None
    if ctx.version_code < REQUIRED_GL:
        loader.release()
        raise ContextError(f"OSMesa: OpenGL {ctx.version_code / 100:.1f} is below the 4.5 needed")
    return GLContext(ctx, "osmesa", loader)


def headless_context(backend: Backend | None = None) -> GLContext:
    """Return a headless OpenGL 4.5 context: `backend` if given, else EGL, else OSMesa.

    Raises
    ------
    ContextError
        Naming, for each backend tried, what failed and the Debian package that provides it.
    """
    order: list[Backend] = [backend] if backend else ["egl", "osmesa"]
    problems = []
    for name in order:
        try:
            return _egl_context() if name == "egl" else _osmesa_context()
        except ContextError as exc:
            problems.append(f"{exc} (package: {PACKAGE_HINT[name]})")
    raise ContextError("no headless OpenGL context: " + "; ".join(problems))


def window_context() -> GLContext:
    """Return the context of the current window (a pyglet window made current beforehand)."""
    try:
        ctx = moderngl.create_context(require=REQUIRED_GL)
    except Exception as exc:
        raise ContextError(f"window: {exc}") from None
    return GLContext(ctx, "window")


def pyglet_config(*, stereo: bool = False, deep: bool = False) -> Any:
    """Return the pyglet GL configuration quadprobe's windows ask for: 4.5 core, double-buffered
    (and quad-buffered, with left and right back buffers, for `stereo`; 10 bits per colour
    channel, 2 of alpha, for `deep`: the rgb10 output)."""
    import pyglet

    # pyglet's annotations declare the base Config abstract; pyglet.gl.Config is the platform's
    return pyglet.gl.Config(  # type: ignore[abstract]
        major_version=REQUIRED_GL // 100,
        minor_version=(REQUIRED_GL // 10) % 10,
        forward_compatible=True,
        double_buffer=True,
        depth_size=0,
        stereo=stereo,
        **({"red_size": 10, "green_size": 10, "blue_size": 10, "alpha_size": 2} if deep else {}),
    )


def open_context(kind: Literal["window", "egl", "osmesa"] | None = None) -> GLContext:
    """Return an OpenGL context: the current pyglet window's, EGL, OSMesa, or (None) headless.

    Headless without a kind tries EGL, then OSMesa; `GLContext.backend` says which it got.
    """
    if kind == "window":
        return window_context()
    return headless_context(kind)
