//! What a bare-metal staticlib needs from its host program (`runtime` feature,
//! `target_os = "none"` only): the heap is the C library's (`malloc`, `realloc`, `free`),
//! and a panic, which the core never raises by design, calls the C library's `abort()`.
//! Newlib (the Teensyduino and arm-none-eabi toolchains' C library) provides all four.
use core::alloc::{GlobalAlloc, Layout};
use core::ffi::c_void;
use core::ptr;

extern "C" {
    fn malloc(size: usize) -> *mut c_void;
    fn realloc(p: *mut c_void, size: usize) -> *mut c_void;
    fn free(p: *mut c_void);
    fn abort() -> !;
}

/// The alignment every `malloc` result has on the supported targets (8 bytes: the ARM
/// EABI's `max_align_t`; larger on 64-bit targets, which is still at least 8).
const MALLOC_ALIGN: usize = 8;

/// The Rust heap on the C heap. Alignments above [`MALLOC_ALIGN`] are served from a block
/// `align` bytes larger, the block's own address stored just below the aligned pointer.
struct CHeap;

// SAFETY: every pointer returned is null or aligned to `layout.align()` with `layout.size()`
// usable bytes, and `dealloc`/`realloc` undo exactly what `alloc` did for that alignment.
unsafe impl GlobalAlloc for CHeap {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if layout.align() <= MALLOC_ALIGN {
            // SAFETY: the C library's allocator; a null result is passed on
            return unsafe { malloc(layout.size()) }.cast();
        }
        let Some(total) = layout.size().checked_add(layout.align()) else {
            return ptr::null_mut();
        };
        // SAFETY: as above
        let raw = unsafe { malloc(total) }.cast::<u8>();
        if raw.is_null() {
            return raw;
        }
        // `raw` is MALLOC_ALIGN-aligned and align > MALLOC_ALIGN (a power of two), so the
        // step is in [MALLOC_ALIGN, align]: room below `p` for one pointer, and
        // `p + size <= raw + total`.
        let step = layout.align() - (raw as usize & (layout.align() - 1));
        // SAFETY: within the block (see above); `p - size_of::<*mut u8>()` is inside it too
        unsafe {
            let p = raw.add(step);
            p.cast::<*mut u8>().sub(1).write_unaligned(raw);
            p
        }
    }

    unsafe fn dealloc(&self, p: *mut u8, layout: Layout) {
        // SAFETY: `p` came from `alloc` with this layout (GlobalAlloc's contract)
        unsafe {
            if layout.align() <= MALLOC_ALIGN {
                free(p.cast());
            } else {
                free(p.cast::<*mut u8>().sub(1).read_unaligned().cast());
            }
        }
    }

    unsafe fn realloc(&self, p: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if layout.align() <= MALLOC_ALIGN {
            // SAFETY: `p` came from `malloc` (small alignments above)
            return unsafe { realloc(p.cast(), new_size) }.cast();
        }
        // SAFETY: GlobalAlloc's contract: `new_size` > 0 and a valid layout with the old
        // alignment; the old block holds `layout.size()` bytes
        unsafe {
            let new = self.alloc(Layout::from_size_align_unchecked(new_size, layout.align()));
            if !new.is_null() {
                ptr::copy_nonoverlapping(p, new, layout.size().min(new_size));
                self.dealloc(p, layout);
            }
            new
        }
    }
}

#[global_allocator]
static HEAP: CHeap = CHeap;

#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    // SAFETY: the C library's abort takes no arguments and does not return
    unsafe { abort() }
}
