//! The sparse symmetric normal matrix: its pattern (upper triangle, CSC) is
//! built once, faer's symbolic analysis with an AMD fill-reducing ordering is
//! done once, and every iteration only refactorises numerically (LDL^T,
//! simplicial, so that the factor can be read for selected inversion).

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::ldlt::factor::LdltRegularization;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LdltRef, SymbolicCholesky,
    SymbolicCholeskyRaw, SymmetricOrdering,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

use super::selinv::{self, SelectedInverse};

/// The index type of the sparse patterns: 32 bits, half the memory of
/// usize (a normal matrix or factor of 2^32 non-zeros would take 32 GB).
pub(crate) type Ix = u32;

/// `i` as a pattern index.
pub(crate) fn ix(i: usize) -> Ix {
    Ix::try_from(i).expect("a sparse pattern of fewer than 2^32 entries")
}

/// A factorisation stopped by a pivot that is exactly zero.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct ZeroPivot;

pub(crate) struct SparseSpd {
    n: usize,
    col_ptr: Vec<Ix>,
    row_idx: Vec<Ix>,
    symbolic: SymbolicCholesky<Ix>,
    l_values: Vec<f64>,
    mem: MemBuffer,
    factored: bool,
}

/// The simplicial LDL^T factor of `P A P^T`: column `j` of `L` starts with
/// `d_j` at `col_ptr[j]`, followed by its sorted sub-diagonal entries.
pub(crate) struct Factor<'a> {
    pub col_ptr: &'a [Ix],
    pub row_idx: &'a [Ix],
    pub values: &'a [f64],
    /// Permuted index of each original unknown.
    pub perm_inv: Vec<usize>,
}

impl SparseSpd {
    /// The pattern from every (row, column) pair that may be non-zero; pairs
    /// are folded into the upper triangle and the diagonal is always present.
    #[cfg(test)]
    pub fn new(n: usize, pairs: impl IntoIterator<Item = (usize, usize)>) -> SparseSpd {
        let mut columns: Vec<Vec<usize>> = (0..n).map(|j| vec![j]).collect();
        for (i, j) in pairs {
            let (r, c) = if i <= j { (i, j) } else { (j, i) };
            columns[c].push(r);
        }
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::new();
        col_ptr.push(0);
        for mut rows in columns {
            rows.sort_unstable();
            rows.dedup();
            row_idx.extend(rows.into_iter().map(ix));
            col_ptr.push(ix(row_idx.len()));
        }
        SparseSpd::from_pattern(n, col_ptr, row_idx, false)
    }

    /// From the upper triangle's pattern (CSC, each column's rows sorted,
    /// its diagonal included), its unknowns `ordered` for elimination
    /// already (no permutation) or not (AMD on this pattern): the symbolic
    /// analysis, done once.
    pub fn from_pattern(n: usize, col_ptr: Vec<Ix>, row_idx: Vec<Ix>, ordered: bool) -> SparseSpd {
        let pattern = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &row_idx);
        let params = CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SIMPLICIAL,
            ..Default::default()
        };
        let ordering = match ordered {
            true => SymmetricOrdering::Identity,
            false => SymmetricOrdering::Amd,
        };
        let symbolic = factorize_symbolic_cholesky(pattern, Side::Upper, ordering, params)
            .expect("symbolic analysis of the normal matrix");
        let scratch = StackReq::any_of(&[
            symbolic.factorize_numeric_ldlt_scratch::<f64>(Par::Seq, Default::default()),
            symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
        ]);
        let l_values = vec![0.0; symbolic.len_val()];
        SparseSpd {
            n,
            col_ptr,
            row_idx,
            symbolic,
            l_values,
            mem: MemBuffer::new(scratch),
            factored: false,
        }
    }

    pub fn size(&self) -> usize {
        self.n
    }

    /// The upper triangle's pattern: column pointers and row indices.
    pub fn pattern(&self) -> (&[Ix], &[Ix]) {
        (&self.col_ptr, &self.row_idx)
    }

    pub fn nnz(&self) -> usize {
        self.row_idx.len()
    }

    /// Position of entry (i, j) in the value array (the upper triangle).
    pub fn position(&self, i: usize, j: usize) -> usize {
        let (r, c) = if i <= j { (i, j) } else { (j, i) };
        let (start, end) = (self.col_ptr[c] as usize, self.col_ptr[c + 1] as usize);
        start
            + self.row_idx[start..end]
                .binary_search(&ix(r))
                .expect("entry in the pattern")
    }

    /// Factorise the matrix with these values (in pattern order). A pivot
    /// that is exactly zero stops it (Err), the factor then unusable; any
    /// other singular or indefinite matrix shows in the pivots.
    pub fn factorize(&mut self, values: &[f64]) -> Result<(), ZeroPivot> {
        let a = SparseColMatRef::new(
            SymbolicSparseColMatRef::new_checked(
                self.n,
                self.n,
                &self.col_ptr,
                None,
                &self.row_idx,
            ),
            values,
        );
        // (after `invert`, the values are the inverse's)
        self.l_values.resize(self.symbolic.len_val(), 0.0);
        let stack = MemStack::new(&mut self.mem);
        let regularization = LdltRegularization {
            dynamic_regularization_signs: None,
            dynamic_regularization_delta: 0.0,
            dynamic_regularization_epsilon: 0.0,
        };
        // Without regularization LDL^T does not fail on an indefinite or
        // nearly singular matrix: the pivots tell (see `pivots`).
        let done = self.symbolic.factorize_numeric_ldlt(
            &mut self.l_values,
            a,
            Side::Upper,
            regularization,
            Par::Seq,
            stack,
            Default::default(),
        );
        self.factored = done.is_ok();
        done.map(|_| ()).map_err(|_| ZeroPivot)
    }

    /// Solve `A x = b` in place.
    pub fn solve(&mut self, b: &mut [f64]) {
        assert!(self.factored);
        let ldlt = LdltRef::new(&self.symbolic, &self.l_values);
        solve_in_place(ldlt, b, &mut self.mem);
    }

    /// Solve `A x = b` in place with scratch of its own, so that threads
    /// may share the factor.
    pub fn solve_shared(&self, b: &mut [f64]) {
        assert!(self.factored);
        let ldlt = LdltRef::new(&self.symbolic, &self.l_values);
        let mut mem = MemBuffer::new(self.symbolic.solve_in_place_scratch::<f64>(1, Par::Seq));
        solve_in_place(ldlt, b, &mut mem);
    }

    /// The permutation, as the permuted position of each original index.
    fn perm_inv(&self) -> Vec<usize> {
        match self.symbolic.perm() {
            Some(p) => p.arrays().1.iter().map(|&i| i as usize).collect(),
            None => (0..self.n).collect(),
        }
    }

    /// The pivot `d` of every original unknown.
    pub fn pivots(&self) -> Vec<f64> {
        let f = self.factor();
        (0..self.n)
            .map(|i| f.values[f.col_ptr[f.perm_inv[i]] as usize])
            .collect()
    }

    /// The inverse on the factor's pattern (selected inversion), computed
    /// over the factor's values: the factor is spent (factorise again to
    /// solve). Read it with `inverse`.
    pub fn invert(&mut self) -> Vec<f64> {
        assert!(self.factored);
        self.factored = false;
        let mut values = std::mem::take(&mut self.l_values);
        let f = self.factor();
        selinv::invert(f.col_ptr, f.row_idx, &mut values);
        values
    }

    /// The inverse that `invert` gave, on this factor's pattern.
    pub fn inverse(&self, values: Vec<f64>) -> SelectedInverse<'_> {
        let f = self.factor();
        SelectedInverse::new(f.col_ptr, f.row_idx, values, f.perm_inv)
    }

    pub fn factor(&self) -> Factor<'_> {
        let SymbolicCholeskyRaw::Simplicial(s) = self.symbolic.raw() else {
            unreachable!("simplicial factorization was forced");
        };
        Factor {
            col_ptr: s.col_ptr(),
            row_idx: s.row_idx(),
            values: &self.l_values,
            perm_inv: self.perm_inv(),
        }
    }
}

fn solve_in_place(ldlt: LdltRef<'_, Ix, f64>, b: &mut [f64], mem: &mut MemBuffer) {
    let n = b.len();
    ldlt.solve_in_place_with_conj(
        Conj::No,
        MatMut::from_column_major_slice_mut(b, n, 1),
        Par::Seq,
        MemStack::new(mem),
    );
}
