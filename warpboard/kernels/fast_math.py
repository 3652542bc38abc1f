# Hardware approximations of float32 reciprocals and roots on CUDA, exact on the CPU.
#
# An IEEE division or square root on a card is about 10 instructions and a branch to a slow
# path; each of these is one instruction of the MUFU unit (rcp, sqrt and rsqrt .approx.ftz: a
# relative error of about 2^-22, denormal arguments and results flushed to zero). They are used
# only in float32 code: the approximate projection (constraints.py), the wind stage (wind.py)
# and the Verlet speed cap (integrate.py). At each use the argument is at least a normal float
# or the result is selected away: the projection's divisor has 1e-30 added, the wind's normal is
# taken only above |e|^2 = 1e-24, the cap's ratio only where |m|^2 > max_move^2. On the CPU they
# are the exact operations (the CPU's bits are the same in every design, and fast_div_sqrt's are
# those of the division it replaces).
import warp as wp

wp.set_module_options({"enable_backward": False})  # no gradients


@wp.func_native("""
#if defined(__CUDA_ARCH__)
float r;
asm("rcp.approx.ftz.f32 %0, %1;" : "=f"(r) : "f"(b));
return r;
#else
return 1.0f / b;
#endif
""")
def fast_reciprocal(b: wp.float32) -> wp.float32: ...


@wp.func_native("""
#if defined(__CUDA_ARCH__)
float r;
asm("sqrt.approx.ftz.f32 %0, %1;" : "=f"(r) : "f"(a));
return r;
#else
return sqrtf(a);
#endif
""")
def fast_sqrt(a: wp.float32) -> wp.float32: ...


@wp.func_native("""
#if defined(__CUDA_ARCH__)
float r;
asm("rsqrt.approx.ftz.f32 %0, %1;" : "=f"(r) : "f"(a));
return r;
#else
return 1.0f / sqrtf(a);
#endif
""")
def fast_rsqrt(a: wp.float32) -> wp.float32: ...


@wp.func_native("""
#if defined(__CUDA_ARCH__)
float r;
asm("rsqrt.approx.ftz.f32 %0, %1;" : "=f"(r) : "f"(b));
return a * r;
#else
return a / sqrtf(b);
#endif
""")
def fast_div_sqrt(a: wp.float32, b: wp.float32) -> wp.float32:
    """``a / sqrt(b)``."""
    ...
