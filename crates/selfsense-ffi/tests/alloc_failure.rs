//! On a heap too small for the pipeline, `ss_pipeline_new` returns `SS_ERR_ALLOC` (the
//! allocation the core would make aborts the program otherwise): this test binary's heap
//! refuses every block above 64 MiB.
use selfsense_ffi::*;
use std::alloc::{GlobalAlloc, Layout, System};
use std::ffi::{c_char, CStr};
use std::ptr::null_mut;

const LIMIT: usize = 64 << 20;

struct Limited;

// SAFETY: the system allocator's blocks, or null (a refusal)
unsafe impl GlobalAlloc for Limited {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if l.size() > LIMIT {
            return null_mut();
        }
        // SAFETY: forwarded with the caller's layout
        unsafe { System.alloc(l) }
    }

    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: `p` came from `alloc` with `l`
        unsafe { System.dealloc(p, l) }
    }

    unsafe fn realloc(&self, p: *mut u8, l: Layout, new_size: usize) -> *mut u8 {
        if new_size > LIMIT {
            return null_mut();
        }
        // SAFETY: forwarded with the caller's arguments
        unsafe { System.realloc(p, l, new_size) }
    }
}

#[global_allocator]
static HEAP: Limited = Limited;

#[test]
fn a_pipeline_larger_than_the_heap_is_an_allocation_error() {
    let mut cfg = std::mem::MaybeUninit::<SsConfig>::uninit();
    // SAFETY: valid pointers to local memory throughout
    unsafe {
        ss_config_default(cfg.as_mut_ptr(), 40e3, 1e3, 1 << 24); // 2^24 samples: 671 MB
        let mut p = null_mut();
        let mut msg = [0 as c_char; 200];
        let st = ss_pipeline_new(cfg.as_ptr(), &mut p, msg.as_mut_ptr(), msg.len());
        let m = CStr::from_ptr(msg.as_ptr()).to_str().unwrap();
        assert_eq!(st, SS_ERR_ALLOC, "{m}");
        assert!(p.is_null());
        assert!(m.starts_with("could not allocate 671088768 bytes"), "{m}");
        // the same configuration with a window the heap holds builds
        let mut c = cfg.assume_init();
        (c.window_length, c.hop) = (400, 400);
        assert_eq!(ss_pipeline_new(&c, &mut p, null_mut(), 0), SS_OK);
        ss_pipeline_free(p);
    }
}
