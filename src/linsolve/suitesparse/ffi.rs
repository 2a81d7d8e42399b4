//! Hand-written bindings to the dozen UMFPACK and CHOLMOD calls the
//! backends use, for SuiteSparse 5.x (CHOLMOD 3, UMFPACK 5; Debian's
//! `libsuitesparse-dev`), 64-bit index versions (`_l_`, `_dl_`) only:
//! `SuiteSparse_long` is `i64` on the 64-bit Linux targets this builds for,
//! so sprs' `usize` CSC arrays pass without a copy.
//!
//! The `repr(C)` structs mirror `cholmod_core.h` field by field;
//! `layout_matches_the_c_headers` (tests) compiles a C program against the
//! installed headers and compares every offset used here, and
//! [`check_version`] refuses another CHOLMOD major version at run time.
//! Only the fields of `cholmod_common` up to `blas_ok` are named; the rest
//! (SPQR and GPU statistics) is opaque padding of the right total size.

#![allow(non_camel_case_types, non_snake_case, dead_code)]

use std::os::raw::{c_char, c_int, c_void};

/// `SuiteSparse_long`.
pub type SsLong = i64;

pub const CHOLMOD_LONG: c_int = 2;
pub const CHOLMOD_REAL: c_int = 1;
pub const CHOLMOD_DOUBLE: c_int = 0;
pub const CHOLMOD_OK: c_int = 0;
pub const CHOLMOD_NOT_POSDEF: c_int = 1;
pub const CHOLMOD_SUPERNODAL: c_int = 2;
pub const CHOLMOD_AUTO: c_int = 1;
/// `sys` of `cholmod_l_solve2`: solve `A x = b`.
pub const CHOLMOD_A: c_int = 0;
/// `CHOLMOD_MAXMETHODS + 1`.
const N_METHODS: usize = 10;

pub const UMFPACK_CONTROL: usize = 20;
pub const UMFPACK_INFO: usize = 90;
pub const UMFPACK_PRL: usize = 0;
pub const UMFPACK_IRSTEP: usize = 7;
/// `sys` of `umfpack_dl_wsolve`: solve `A x = b`.
pub const UMFPACK_A: SsLong = 0;
pub const UMFPACK_OK: SsLong = 0;
pub const UMFPACK_WARNING_SINGULAR_MATRIX: SsLong = 1;

/// `cholmod_sparse`: a compressed-column matrix.
#[repr(C)]
pub struct cholmod_sparse {
    pub nrow: usize,
    pub ncol: usize,
    pub nzmax: usize,
    pub p: *mut c_void,
    pub i: *mut c_void,
    pub nz: *mut c_void,
    pub x: *mut c_void,
    pub z: *mut c_void,
    /// 0 unsymmetric, > 0 upper triangle used, < 0 lower triangle used.
    pub stype: c_int,
    pub itype: c_int,
    pub xtype: c_int,
    pub dtype: c_int,
    pub sorted: c_int,
    pub packed: c_int,
}

/// `cholmod_dense`: a column-major dense matrix.
#[repr(C)]
pub struct cholmod_dense {
    pub nrow: usize,
    pub ncol: usize,
    pub nzmax: usize,
    /// Leading dimension.
    pub d: usize,
    pub x: *mut c_void,
    pub z: *mut c_void,
    pub xtype: c_int,
    pub dtype: c_int,
}

/// `cholmod_factor`: a symbolic, simplicial or supernodal factor.
#[repr(C)]
pub struct cholmod_factor {
    pub n: usize,
    /// Column at which a Cholesky factorization failed (n on success).
    pub minor: usize,
    /// Fill-reducing permutation: row k of L is row `Perm[k]` of A.
    pub Perm: *mut c_void,
    pub ColCount: *mut c_void,
    pub IPerm: *mut c_void,
    pub nzmax: usize,
    pub p: *mut c_void,
    pub i: *mut c_void,
    pub x: *mut c_void,
    pub z: *mut c_void,
    pub nz: *mut c_void,
    pub next: *mut c_void,
    pub prev: *mut c_void,
    pub nsuper: usize,
    pub ssize: usize,
    pub xsize: usize,
    pub maxcsize: usize,
    pub maxesize: usize,
    pub super_: *mut c_void,
    pub pi: *mut c_void,
    pub px: *mut c_void,
    pub s: *mut c_void,
    pub ordering: c_int,
    pub is_ll: c_int,
    pub is_super: c_int,
    pub is_monotonic: c_int,
    pub itype: c_int,
    pub xtype: c_int,
    pub dtype: c_int,
    pub useGPU: c_int,
}

/// One entry of `cholmod_common.method`.
#[repr(C)]
pub struct cholmod_method {
    pub lnz: f64,
    pub fl: f64,
    pub prune_dense: f64,
    pub prune_dense2: f64,
    pub nd_oksep: f64,
    pub other_1: [f64; 4],
    pub nd_small: usize,
    pub other_2: [usize; 4],
    pub aggressive: c_int,
    pub order_for_lu: c_int,
    pub nd_compress: c_int,
    pub nd_camd: c_int,
    pub nd_components: c_int,
    pub ordering: c_int,
    pub other_3: [usize; 4],
}

/// Size of `cholmod_common` in CHOLMOD 3.0 (x86_64), bytes.
pub const COMMON_SIZE: usize = 2664;
/// Offset of the first field after `blas_ok`, bytes.
const COMMON_NAMED: usize = 2080;

/// `cholmod_common`: parameters, statistics and workspace.
#[repr(C)]
pub struct cholmod_common {
    pub dbound: f64,
    pub grow0: f64,
    pub grow1: f64,
    pub grow2: usize,
    pub maxrank: usize,
    pub supernodal_switch: f64,
    pub supernodal: c_int,
    pub final_asis: c_int,
    pub final_super: c_int,
    pub final_ll: c_int,
    pub final_pack: c_int,
    pub final_monotonic: c_int,
    pub final_resymbol: c_int,
    pub zrelax: [f64; 3],
    pub nrelax: [usize; 3],
    pub prefer_zomplex: c_int,
    pub prefer_upper: c_int,
    pub quick_return_if_not_posdef: c_int,
    pub prefer_binary: c_int,
    /// Print level (0: nothing).
    pub print: c_int,
    pub precise: c_int,
    pub try_catch: c_int,
    pub error_handler: Option<unsafe extern "C" fn(c_int, *const c_char, c_int, *const c_char)>,
    pub nmethods: c_int,
    pub current: c_int,
    pub selected: c_int,
    pub method: [cholmod_method; N_METHODS],
    pub postorder: c_int,
    pub default_nesdis: c_int,
    pub metis_memory: f64,
    pub metis_dswitch: f64,
    pub metis_nswitch: usize,
    pub nrow: usize,
    pub mark: SsLong,
    pub iworksize: usize,
    pub xworksize: usize,
    pub Flag: *mut c_void,
    pub Head: *mut c_void,
    pub Xwork: *mut c_void,
    pub Iwork: *mut c_void,
    pub itype: c_int,
    pub dtype: c_int,
    pub no_workspace_reallocate: c_int,
    /// Status of the last call (`CHOLMOD_OK`, a warning > 0, an error < 0).
    pub status: c_int,
    pub fl: f64,
    pub lnz: f64,
    pub anz: f64,
    pub modfl: f64,
    pub malloc_count: usize,
    pub memory_usage: usize,
    pub memory_inuse: usize,
    pub nrealloc_col: f64,
    pub nrealloc_factor: f64,
    pub ndbounds_hit: f64,
    pub rowfacfl: f64,
    pub aatfl: f64,
    pub called_nd: c_int,
    pub blas_ok: c_int,
    /// SPQR and GPU fields, not used here.
    pub rest: [u8; COMMON_SIZE - COMMON_NAMED],
}

extern "C" {
    fn dlsym(handle: *mut std::ffi::c_void, symbol: *const std::ffi::c_char) -> *mut std::ffi::c_void;
}

/// `openblas_set_num_threads(n)` of the BLAS the process has loaded, if it
/// is OpenBLAS (found by `dlsym` in the global scope); nothing otherwise.
pub fn openblas_set_num_threads(n: c_int) {
    // RTLD_DEFAULT: the global symbol scope (a null handle on glibc).
    // SAFETY: the name is a NUL-terminated string; a non-null result is
    // OpenBLAS's `void openblas_set_num_threads(int)`.
    unsafe {
        let f = dlsym(std::ptr::null_mut(), c"openblas_set_num_threads".as_ptr());
        if !f.is_null() {
            let f: extern "C" fn(c_int) = std::mem::transmute(f);
            f(n);
        }
    }
}

#[link(name = "cholmod")]
extern "C" {
    pub fn cholmod_l_version(version: *mut c_int) -> c_int;
    pub fn cholmod_l_start(c: *mut cholmod_common) -> c_int;
    pub fn cholmod_l_finish(c: *mut cholmod_common) -> c_int;
    pub fn cholmod_l_analyze(a: *mut cholmod_sparse, c: *mut cholmod_common) -> *mut cholmod_factor;
    pub fn cholmod_l_factorize(a: *mut cholmod_sparse, l: *mut cholmod_factor, c: *mut cholmod_common) -> c_int;
    pub fn cholmod_l_copy_factor(l: *mut cholmod_factor, c: *mut cholmod_common) -> *mut cholmod_factor;
    pub fn cholmod_l_free_factor(l: *mut *mut cholmod_factor, c: *mut cholmod_common) -> c_int;
    #[allow(clippy::too_many_arguments)]
    pub fn cholmod_l_solve2(
        sys: c_int,
        l: *mut cholmod_factor,
        b: *mut cholmod_dense,
        bset: *mut cholmod_sparse,
        x: *mut *mut cholmod_dense,
        xset: *mut *mut cholmod_sparse,
        y: *mut *mut cholmod_dense,
        e: *mut *mut cholmod_dense,
        c: *mut cholmod_common,
    ) -> c_int;
    pub fn cholmod_l_free_dense(x: *mut *mut cholmod_dense, c: *mut cholmod_common) -> c_int;
    pub fn cholmod_l_updown(
        update: c_int,
        cmat: *mut cholmod_sparse,
        l: *mut cholmod_factor,
        c: *mut cholmod_common,
    ) -> c_int;
}

#[link(name = "umfpack")]
extern "C" {
    pub fn umfpack_dl_defaults(control: *mut f64);
    pub fn umfpack_dl_symbolic(
        n_row: SsLong,
        n_col: SsLong,
        ap: *const SsLong,
        ai: *const SsLong,
        ax: *const f64,
        symbolic: *mut *mut c_void,
        control: *const f64,
        info: *mut f64,
    ) -> SsLong;
    pub fn umfpack_dl_numeric(
        ap: *const SsLong,
        ai: *const SsLong,
        ax: *const f64,
        symbolic: *mut c_void,
        numeric: *mut *mut c_void,
        control: *const f64,
        info: *mut f64,
    ) -> SsLong;
    #[allow(clippy::too_many_arguments)]
    pub fn umfpack_dl_wsolve(
        sys: SsLong,
        ap: *const SsLong,
        ai: *const SsLong,
        ax: *const f64,
        x: *mut f64,
        b: *const f64,
        numeric: *mut c_void,
        control: *const f64,
        info: *mut f64,
        wi: *mut SsLong,
        w: *mut f64,
    ) -> SsLong;
    pub fn umfpack_dl_get_lunz(
        lnz: *mut SsLong,
        unz: *mut SsLong,
        n_row: *mut SsLong,
        n_col: *mut SsLong,
        nz_udiag: *mut SsLong,
        numeric: *mut c_void,
    ) -> SsLong;
    pub fn umfpack_dl_free_symbolic(symbolic: *mut *mut c_void);
    pub fn umfpack_dl_free_numeric(numeric: *mut *mut c_void);
}

/// The CHOLMOD version these structs mirror, or an error naming the one
/// found.
pub fn check_version() -> Result<(), String> {
    let mut v: [c_int; 3] = [0; 3];
    // SAFETY: writes three ints into `v`.
    unsafe { cholmod_l_version(v.as_mut_ptr()) };
    if v[0] == 3 {
        Ok(())
    } else {
        Err(format!(
            "CHOLMOD {}.{}.{} found; these bindings mirror the structs of CHOLMOD 3 (SuiteSparse 5)",
            v[0], v[1], v[2]
        ))
    }
}

/// Views a CSC index array as `SuiteSparse_long`s.
pub fn as_long(a: &[usize]) -> *const SsLong {
    const _: () = assert!(std::mem::size_of::<usize>() == std::mem::size_of::<SsLong>());
    a.as_ptr().cast()
}
