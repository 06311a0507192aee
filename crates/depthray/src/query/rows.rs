//! The rows of three coordinates that ray queries read (origins, directions, points): slices
//! of `[f64; 3]` or `[f32; 3]`, or memory lent by a caller that cannot promise Rust's aliasing
//! rules ([`LentRows`], a NumPy array read without the GIL), each read in place by the tasks
//! that use it: no copy of the input.

use std::marker::PhantomData;

use crate::mesh::Coord;
use crate::simd::prefetch;

/// Rows of three coordinates, read one row at a time.
pub trait Rows: Sync {
    /// How many rows.
    fn count(&self) -> usize;
    /// Row `i` (`i < count()`) in f64.
    fn row(&self, i: usize) -> [f64; 3];
    /// Starts loading row `i`, which is read soon (any `i`: past the end it does nothing).
    fn prefetch(&self, i: usize) {
        let _ = i;
    }
}

impl<T: Coord> Rows for [[T; 3]] {
    fn count(&self) -> usize {
        self.len()
    }
    #[inline]
    fn prefetch(&self, i: usize) {
        prefetch(self.as_ptr().wrapping_add(i));
    }
    #[inline]
    fn row(&self, i: usize) -> [f64; 3] {
        self[i].map(Into::into)
    }
}

impl<T: Coord> Rows for Vec<[T; 3]> {
    fn count(&self) -> usize {
        self.len()
    }
    #[inline]
    fn prefetch(&self, i: usize) {
        self.as_slice().prefetch(i);
    }
    #[inline]
    fn row(&self, i: usize) -> [f64; 3] {
        self[i].map(Into::into)
    }
}

impl<T: Coord, const N: usize> Rows for [[T; 3]; N] {
    fn count(&self) -> usize {
        N
    }
    #[inline]
    fn row(&self, i: usize) -> [f64; 3] {
        self[i].map(Into::into)
    }
}

/// Rows in memory the caller lends for `'a` but that others may write meanwhile (a NumPy
/// array while the GIL is released), of `f64` or `f32` values. Each coordinate is read
/// exactly once, with a volatile load, so a concurrent write can only change the values a
/// query sees (which it checks as it checks any input), never make a check pass on one value
/// and the trace use another.
#[derive(Clone, Copy)]
pub struct LentRows<'a> {
    ptr: Lent,
    len: usize,
    _lent: PhantomData<&'a [f64]>,
}

#[derive(Clone, Copy)]
enum Lent {
    F64(*const f64),
    F32(*const f32),
}

// SAFETY: `LentRows` only reads, through volatile loads of plain numbers (see `LentRows::f64`).
unsafe impl Sync for LentRows<'_> {}
// SAFETY: as above.
unsafe impl Send for LentRows<'_> {}

impl<'a> LentRows<'a> {
    /// The `len` rows of `f64` at `ptr`.
    ///
    /// # Safety
    /// `ptr` is aligned and valid for reads of `3 * len` values for `'a`: the memory stays
    /// allocated, though its values may change.
    pub unsafe fn f64(ptr: *const f64, len: usize) -> LentRows<'a> {
        LentRows {
            ptr: Lent::F64(ptr),
            len,
            _lent: PhantomData,
        }
    }

    /// The `len` rows of `f32` at `ptr`.
    ///
    /// # Safety
    /// As [`LentRows::f64`].
    pub unsafe fn f32(ptr: *const f32, len: usize) -> LentRows<'a> {
        LentRows {
            ptr: Lent::F32(ptr),
            len,
            _lent: PhantomData,
        }
    }
}

impl Rows for LentRows<'_> {
    fn count(&self) -> usize {
        self.len
    }
    #[inline]
    fn prefetch(&self, i: usize) {
        match self.ptr {
            Lent::F64(p) => prefetch(p.wrapping_add(3 * i)),
            Lent::F32(p) => prefetch(p.wrapping_add(3 * i)),
        }
    }
    #[inline]
    fn row(&self, i: usize) -> [f64; 3] {
        assert!(i < self.len);
        // SAFETY: `i < len`, and the constructors' contract makes the `3 * len` values
        // readable for `'a`.
        unsafe {
            match self.ptr {
                Lent::F64(p) => [0, 1, 2].map(|k| p.add(3 * i + k).read_volatile()),
                Lent::F32(p) => [0, 1, 2].map(|k| p.add(3 * i + k).read_volatile().into()),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_of_rows_reads_the_same_values() {
        let v64 = vec![[1.0f64, -2.5, 3.25], [1e300, -0.0, f64::MIN_POSITIVE]];
        let v32: Vec<[f32; 3]> = vec![[1.0, -2.5, 3.25], [0.1, -0.0, 1e-40]];
        // SAFETY: the vectors outlive the views and are not written.
        let lent64 = unsafe { LentRows::f64(v64.as_ptr().cast(), v64.len()) };
        let lent32 = unsafe { LentRows::f32(v32.as_ptr().cast(), v32.len()) };
        for i in 0..2 {
            assert_eq!(lent64.row(i), v64[i]);
            assert_eq!(v64.as_slice().row(i), v64[i]);
            let wide = v32[i].map(f64::from);
            assert_eq!(lent32.row(i).map(f64::to_bits), wide.map(f64::to_bits));
            assert_eq!(v32.row(i), wide);
        }
        assert_eq!(
            (lent64.count(), lent32.count(), [[0.0f64; 3]; 4].count()),
            (2, 2, 4)
        );
    }

    #[test]
    #[should_panic]
    fn a_row_past_the_end_is_refused() {
        let v = [[0.0f64; 3]];
        // SAFETY: `v` outlives the view.
        let lent = unsafe { LentRows::f64(v.as_ptr().cast(), 1) };
        lent.row(1);
    }
}
