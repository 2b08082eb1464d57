//! Per-stage storage in one buffer: a matrix of the same shape per stage,
//! all in one column-major buffer (HPIPM's and acados's layout), and lists
//! of any length per stage, one after the other. One allocation where a
//! `Vec` per stage takes one each, and the whole horizon one slice, which
//! is what a solver carved from a caller's memory needs.

use alloc::vec::Vec;
use nalgebra::{DMatrixView, DMatrixViewMut};

/// One stage's matrix, to write.
pub type BlockMut<'a> = DMatrixViewMut<'a, f64>;

/// `count` matrices of `rows x cols`, stage `k`'s at `k * rows * cols`.
#[derive(Clone, Debug, PartialEq)]
pub struct StageMatrices {
    values: Vec<f64>,
    rows: usize,
    cols: usize,
    count: usize,
}

impl StageMatrices {
    /// `count` zero matrices of `rows x cols`.
    pub fn zeros((rows, cols): (usize, usize), count: usize) -> Self {
        StageMatrices { values: vec![0.0; rows * cols * count], rows, cols, count }
    }

    /// `count` identity matrices of `n x n`.
    pub fn identities(n: usize, count: usize) -> Self {
        let mut blocks = StageMatrices::zeros((n, n), count);
        for k in 0..count {
            blocks.slice_mut(k).iter_mut().step_by(n + 1).for_each(|v| *v = 1.0);
        }
        blocks
    }

    /// The number of stages.
    #[inline]
    pub fn len(&self) -> usize {
        self.count
    }

    /// Stage `k`'s matrix, column-major.
    #[inline]
    pub fn slice(&self, k: usize) -> &[f64] {
        let size = self.rows * self.cols;
        &self.values[k * size..(k + 1) * size]
    }

    /// Stage `k`'s matrix, column-major, to write.
    #[inline]
    pub fn slice_mut(&mut self, k: usize) -> &mut [f64] {
        let size = self.rows * self.cols;
        &mut self.values[k * size..(k + 1) * size]
    }

    /// Stage `k`'s matrix to write and stage `k + 1`'s to read (a backward
    /// recursion's pair).
    #[inline]
    pub fn stage_and_next_mut(&mut self, k: usize) -> (&mut [f64], &[f64]) {
        let size = self.rows * self.cols;
        let (this, next) = self.values[k * size..(k + 2) * size].split_at_mut(size);
        (this, next)
    }

    /// Stage `k`'s matrix as a matrix view.
    #[inline]
    pub fn view(&self, k: usize) -> DMatrixView<'_, f64> {
        let (rows, cols) = (self.rows, self.cols);
        DMatrixView::from_slice(self.slice(k), rows, cols)
    }

    /// Stage `k`'s matrix as a mutable matrix view.
    #[inline]
    pub fn view_mut(&mut self, k: usize) -> DMatrixViewMut<'_, f64> {
        let (rows, cols) = (self.rows, self.cols);
        DMatrixViewMut::from_slice(self.slice_mut(k), rows, cols)
    }

    /// Every stage's matrix, one after the other.
    #[inline]
    pub fn as_slice(&self) -> &[f64] {
        &self.values
    }

    /// Every stage's matrix, one after the other, to write.
    #[cfg(test)]
    pub fn as_mut_slice(&mut self) -> &mut [f64] {
        &mut self.values
    }
}

/// A list per stage, all in one buffer (compressed rows): stage `k`'s
/// items are `items[start[k]..start[k + 1]]`. Built stage after stage.
#[derive(Clone, Debug, PartialEq)]
pub struct StageLists<T> {
    items: Vec<T>,
    start: Vec<usize>,
}

impl<T> Default for StageLists<T> {
    fn default() -> Self {
        StageLists { items: Vec::new(), start: vec![0] }
    }
}

impl<T> StageLists<T> {
    /// Appends `item` to the stage being built.
    pub fn push(&mut self, item: T) {
        self.items.push(item);
    }

    /// Ends the stage being built; the next push starts the next one.
    pub fn end_stage(&mut self) {
        self.start.push(self.items.len());
    }

    /// Stage `k`'s items.
    #[inline]
    pub fn stage(&self, k: usize) -> &[T] {
        &self.items[self.start[k]..self.start[k + 1]]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_stage_is_its_own_column_major_block() {
        let mut blocks = StageMatrices::zeros((2, 3), 4);
        assert_eq!((blocks.len(), blocks.view(0).shape(), blocks.as_slice().len()), (4, (2, 3), 24));
        blocks.view_mut(2)[(1, 2)] = 5.0;
        blocks.slice_mut(3)[0] = 7.0;
        assert_eq!(blocks.slice(2)[1 + 2 * 2], 5.0);
        assert_eq!(blocks.as_slice()[2 * 6 + 5], 5.0);
        assert_eq!(blocks.view(3)[(0, 0)], 7.0);
        assert_eq!(blocks.as_slice().iter().filter(|v| **v != 0.0).count(), 2);
    }

    #[test]
    fn identities_are_one_on_each_diagonal() {
        let blocks = StageMatrices::identities(3, 2);
        for k in 0..2 {
            assert_eq!(blocks.view(k), nalgebra::DMatrix::<f64>::identity(3, 3));
        }
        assert_eq!(StageMatrices::identities(0, 4).len(), 4);
    }

    #[test]
    fn each_stage_lists_what_was_pushed_before_it_ended() {
        let mut lists = StageLists::default();
        lists.push(1);
        lists.push(2);
        lists.end_stage();
        lists.end_stage();
        lists.push(3);
        lists.end_stage();
        assert_eq!((lists.stage(0), lists.stage(1), lists.stage(2)), (&[1, 2][..], &[][..], &[3][..]));
    }

    #[test]
    fn empty_blocks_keep_their_stage_count() {
        let blocks = StageMatrices::zeros((3, 0), 5);
        assert_eq!((blocks.len(), blocks.view(4).shape()), (5, (3, 0)));
    }
}
