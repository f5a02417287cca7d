//! Selected inversion: the entries of `A^-1` on the pattern of its sparse
//! LDL^T factor, without forming the inverse (Takahashi, Fagan & Chen 1973;
//! Erisman & Tinney 1975). With `Z = A^-1` (permuted), for j from n-1 down:
//!
//! ```text
//! Z_ij = - sum_{k in L(:,j), k > j} L_kj Z_ik      for i in L(:,j), i > j
//! Z_jj = 1/d_j - sum_{k in L(:,j), k > j} L_kj Z_kj
//! ```
//!
//! Every `Z_ik` needed lies on the pattern, because the sub-diagonal pattern
//! of a column of `L` is a clique of the filled graph. The work is the sum of
//! the squared column counts, the same order as the factorization.

//!
//! The columns of `Z` are computed from the last to the first, and column
//! `j` reads only the columns after it: so `Z` overwrites the factor's
//! values in place, and the inverse costs no memory beyond the factor.

use super::sparse::Ix;

/// `Z = A^-1` on the pattern of the factor `L`, sharing its pattern.
pub(crate) struct SelectedInverse<'a> {
    col_ptr: &'a [Ix],
    row_idx: &'a [Ix],
    /// Z on the pattern of L (the diagonal slot holds Z_jj).
    values: Vec<f64>,
    perm_inv: Vec<usize>,
}

/// Overwrite an LDL^T factor's values (column `j`: `d_j` then its sorted
/// sub-diagonal entries, on the pattern `col_ptr`, `row_idx`) with `Z`.
pub(crate) fn invert(col_ptr: &[Ix], row_idx: &[Ix], values: &mut [f64]) {
    let n = col_ptr.len() - 1;
    let at = |j: usize| col_ptr[j] as usize;
    // Column j's sub-diagonal rows r_p (sorted) with L_pj, and the sums
    // s_p = sum_q L_qj Z_(r_p, r_q). Each stored Z_(r_q, r_p), q > p (in
    // column r_p, which holds every r_q: the clique), serves two sums; it
    // is found by walking column r_p alongside the r_q, both ascending.
    let mut column: Vec<(usize, f64)> = Vec::new();
    let mut sums: Vec<f64> = Vec::new();
    for j in (0..n).rev() {
        let (start, end) = (at(j), at(j + 1));
        column.clear();
        column.extend((start + 1..end).map(|p| (row_idx[p] as usize, values[p])));
        sums.clear();
        sums.resize(column.len(), 0.0);
        for (p, &(rp, lp)) in column.iter().enumerate() {
            // (rows[at(rp)] is r_p's own diagonal)
            sums[p] += lp * values[at(rp)];
            let mut t = at(rp) + 1;
            for (q, &(rq, lq)) in column.iter().enumerate().skip(p + 1) {
                while (row_idx[t] as usize) < rq {
                    t += 1;
                }
                debug_assert_eq!(row_idx[t] as usize, rq, "clique entry on the pattern");
                let z = values[t];
                sums[p] += lq * z;
                sums[q] += lp * z;
            }
        }
        let mut diag = 1.0 / values[start];
        for ((&(_, lp), s), v) in column.iter().zip(&sums).zip(&mut values[start + 1..end]) {
            *v = -s;
            diag += lp * s;
        }
        values[start] = diag;
    }
}

impl<'a> SelectedInverse<'a> {
    /// From `Z` on the factor's pattern (`invert`) and its permutation.
    pub fn new(
        col_ptr: &'a [Ix],
        row_idx: &'a [Ix],
        values: Vec<f64>,
        perm_inv: Vec<usize>,
    ) -> SelectedInverse<'a> {
        SelectedInverse {
            col_ptr,
            row_idx,
            values,
            perm_inv,
        }
    }

    /// `(A^-1)_ab` of original unknowns a and b, if it lies on the pattern.
    pub fn get(&self, a: usize, b: usize) -> Option<f64> {
        let (i, j) = (self.perm_inv[a], self.perm_inv[b]);
        let (r, c) = if i >= j { (i, j) } else { (j, i) };
        let start = self.col_ptr[c] as usize;
        let rows = &self.row_idx[start..self.col_ptr[c + 1] as usize];
        rows.binary_search(&(r as Ix))
            .ok()
            .map(|p| self.values[start + p])
    }
}

#[cfg(test)]
mod tests {
    use super::super::sparse::SparseSpd;
    use nalgebra::DMatrix;

    #[test]
    fn selected_inverse_matches_the_dense_inverse_on_the_pattern() {
        // A random sparse SPD matrix: a chain with a few long links.
        let n = 40;
        let mut pairs = Vec::new();
        let mut dense = DMatrix::<f64>::zeros(n, n);
        for i in 0..n {
            for j in [i + 1, i + 3, i + 17] {
                if j < n {
                    let v = 0.3 * (((i * 7 + j * 13) % 11) as f64 / 11.0 - 0.5);
                    pairs.push((i, j));
                    dense[(i, j)] = v;
                    dense[(j, i)] = v;
                }
            }
            dense[(i, i)] = 2.0 + (i % 5) as f64;
        }
        let mut spd = SparseSpd::new(n, pairs.iter().copied());
        let mut values = vec![0.0; spd.nnz()];
        for j in 0..n {
            for i in 0..=j {
                if dense[(i, j)] != 0.0 {
                    values[spd.position(i, j)] = dense[(i, j)];
                }
            }
        }
        spd.factorize(&values).unwrap();
        let inv = dense.clone().try_inverse().unwrap();
        // The solve and the pivots first: the inversion consumes the factor.
        let mut b: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let want = &inv * DMatrix::from_column_slice(n, 1, &b);
        spd.solve(&mut b);
        assert!((DMatrix::from_column_slice(n, 1, &b) - want).amax() < 1e-12);
        // Pivots of an SPD matrix are positive.
        assert!(spd.pivots().iter().all(|d| *d > 0.0));
        let inverse = spd.invert();
        let z = spd.inverse(inverse);
        let mut checked = 0;
        for a in 0..n {
            for b in 0..n {
                if let Some(v) = z.get(a, b) {
                    assert!(
                        (v - inv[(a, b)]).abs() < 1e-12,
                        "({a},{b}): {v} vs {}",
                        inv[(a, b)]
                    );
                    checked += 1;
                }
            }
        }
        // The whole diagonal and every original entry lie on the pattern.
        assert!(checked >= n + 2 * pairs.len());
        for &(i, j) in &pairs {
            assert!(z.get(i, j).is_some());
        }
    }
}
