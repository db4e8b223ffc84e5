"""The BLAS binding of the fused passes: MKL's bfloat16 and float32 products, found by name in
PyTorch's own library, bfloat16 rounding and a vectorised exp."""

from __future__ import annotations

import ctypes
from pathlib import Path

import llvmlite.binding as llvm
import numba
import numpy as np
import torch
from numba import types

_LIB = Path(torch.__file__).parent / "lib" / "libtorch_cpu.so"
_BF16_GEMM = "cblas_gemm_bf16bf16f32"
_F32_GEMM = "sgemm_"
_MKL_THREADS_LOCAL = "MKL_Set_Num_Threads_Local"


def _has_mkl() -> bool:
    try:
        lib = ctypes.CDLL(str(_LIB))
        getattr(lib, _BF16_GEMM), getattr(lib, _F32_GEMM), getattr(lib, _MKL_THREADS_LOCAL)
    except (OSError, AttributeError):
        return False
    # Compiled code finds the symbols by name (so numba can cache it to disk).
    llvm.load_library_permanently(str(_LIB))
    return True


_MKL = _has_mkl()


def native_bf16() -> bool:
    """Whether this CPU multiplies bfloat16 natively (AMX-BF16 or AVX512-BF16). Without it
    MKL emulates the products of `sgd = "fused"`: measured on a 2-core Xeon without either,
    a SARL step took 12.2 ms against 7.9 ms in float32, and 32-36 ms each with two processes
    at once (float32: 8.9-9.7 ms; `python benchmarks/bf16.py`)."""
    try:
        flags = Path("/proc/cpuinfo").read_text()
    except OSError:
        return False
    return " amx_bf16" in flags or " avx512_bf16" in flags


# Pointers are passed as 64-bit integers (the same registers in the x86-64 ABI).
_i32, _f32, _ptr = types.int32, types.float32, types.int64
_gemm_bf16_c = types.ExternalFunction(
    _BF16_GEMM,
    types.void(_i32, _i32, _i32, _i32, _i32, _i32, _f32, _ptr, _i32, _ptr, _i32, _f32, _ptr, _i32),
)
_sgemm_c = types.ExternalFunction(_F32_GEMM, types.void(*[_ptr] * 13))
_mkl_threads_local = types.ExternalFunction(_MKL_THREADS_LOCAL, _i32(_i32))

_ROW_MAJOR, _NO_TRANS, _TRANS = 101, 111, 112
_N, _T = 78, 84  # 'N', 'T'

# Reassociation lets LLVM vectorise the reductions; no "nnan"/"ninf", the code relies on inf.
_JIT = dict(cache=True, error_model="numpy", fastmath={"reassoc", "contract", "nsz", "arcp"})


# ----------------------------------------------------------------------------------------------
# matrix products C = op(A) op(B) + beta C, row-major


@numba.njit(**_JIT)
def _mm_bf16(ta: bool, tb: bool, a: np.ndarray, b: np.ndarray, c: np.ndarray, beta: float) -> None:
    m, n = c.shape
    k = a.shape[0] if ta else a.shape[1]
    _gemm_bf16_c(
        _ROW_MAJOR,
        _TRANS if ta else _NO_TRANS,
        _TRANS if tb else _NO_TRANS,
        m,
        n,
        k,
        1.0,
        a.ctypes.data,
        a.shape[1],
        b.ctypes.data,
        b.shape[1],
        beta,
        c.ctypes.data,
        n,
    )


@numba.njit(**_JIT)
def _mm_f32(ta: bool, tb: bool, a: np.ndarray, b: np.ndarray, c: np.ndarray, beta: float) -> None:
    # Fortran sgemm is column-major: C^T = op(B)^T op(A)^T with the operands swapped.
    m, n = c.shape
    k = a.shape[0] if ta else a.shape[1]
    ints = np.array([n, m, k, b.shape[1], a.shape[1], n], np.int32)
    flts = np.array([1.0, beta], np.float32)
    chars = np.array([_T if tb else _N, _T if ta else _N], np.uint8)
    _sgemm_c(
        chars[0:].ctypes.data,
        chars[1:].ctypes.data,
        ints[0:].ctypes.data,
        ints[1:].ctypes.data,
        ints[2:].ctypes.data,
        flts[0:].ctypes.data,
        b.ctypes.data,
        ints[3:].ctypes.data,
        a.ctypes.data,
        ints[4:].ctypes.data,
        flts[1:].ctypes.data,
        c.ctypes.data,
        ints[5:].ctypes.data,
    )


@numba.njit(**_JIT)
def _bf16_bits(u: np.uint32) -> np.uint16:
    """The bfloat16 nearest (ties to even) to the float32 whose bits are u, as PyTorch's
    `.to(bfloat16)` rounds."""
    return np.uint16(
        (u + np.uint32(0x7FFF) + ((u >> np.uint32(16)) & np.uint32(1))) >> np.uint32(16)
    )


@numba.njit(**_JIT)
def _to_bf16(src: np.ndarray, dst: np.ndarray) -> None:
    """dst = src rounded to bfloat16 (stored as uint16)."""
    s = src.ravel().view(np.uint32)
    d = dst.ravel()
    for i in range(s.size):
        d[i] = _bf16_bits(s[i])


@numba.njit(**_JIT)
def _exp_nonpositive(x: np.ndarray) -> None:
    """x = exp(x) in place for x <= 0 (a softmax's shifted scores; below -87 it gives
    exp(-87) ~ 1e-38, nothing beside the 1 of the maximum). Written to vectorise, unlike a
    call of libm's expf per element: exp(x) = 2^k p(x - k ln 2), p Cephes' expf
    polynomial, 2^k added into the exponent bits. Relative error < 4e-7 (tested; numpy's
    float32 exp: 2e-7)."""
    n = x.size
    k = np.empty(n, np.int32)
    for i in range(n):
        v = max(x[i], np.float32(-87.0))
        kf = np.floor(v * np.float32(1.4426950408889634) + np.float32(0.5))
        r = v - kf * np.float32(0.693145751953125) - kf * np.float32(1.428606765330187e-06)
        q = np.float32(1.9875691500e-4)
        q = q * r + np.float32(1.3981999507e-3)
        q = q * r + np.float32(8.3334519073e-3)
        q = q * r + np.float32(4.1665795894e-2)
        q = q * r + np.float32(1.6666665459e-1)
        q = q * r + np.float32(5.0000001201e-1)
        x[i] = q * r * r + r + np.float32(1.0)
        k[i] = np.int32(kf) << 23
    bits = x.view(np.int32)
    for i in range(n):
        bits[i] += k[i]
