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

use super::sparse::Factor;

pub(crate) struct SelectedInverse {
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    /// Z on the pattern of L (the diagonal slot holds Z_jj).
    values: Vec<f64>,
    perm_inv: Vec<usize>,
}

impl SelectedInverse {
    pub fn new(f: &Factor<'_>) -> SelectedInverse {
        let n = f.col_ptr.len() - 1;
        let mut z = vec![0.0; f.values.len()];
        let find = |z: &[f64], r: usize, c: usize| -> f64 {
            let start = f.col_ptr[c];
            let rows = &f.row_idx[start..f.col_ptr[c + 1]];
            // rows[0] is the diagonal itself.
            z[start + rows.binary_search(&r).expect("clique entry on the pattern")]
        };
        let mut column: Vec<(usize, f64)> = Vec::new();
        for j in (0..n).rev() {
            let start = f.col_ptr[j];
            let end = f.col_ptr[j + 1];
            column.clear();
            column.extend((start + 1..end).map(|p| (f.row_idx[p], f.values[p])));
            let mut diag = 1.0 / f.values[start];
            for (a, &(i, _)) in column.iter().enumerate() {
                let mut sum = 0.0;
                for (b, &(k, lkj)) in column.iter().enumerate() {
                    let zik = match a.cmp(&b) {
                        std::cmp::Ordering::Equal => z[f.col_ptr[i]],
                        std::cmp::Ordering::Less => find(&z, k, i),
                        std::cmp::Ordering::Greater => find(&z, i, k),
                    };
                    sum += lkj * zik;
                }
                z[start + 1 + a] = -sum;
            }
            for (a, &(_, lkj)) in column.iter().enumerate() {
                diag -= lkj * z[start + 1 + a];
            }
            z[start] = diag;
        }
        SelectedInverse {
            col_ptr: f.col_ptr.to_vec(),
            row_idx: f.row_idx.to_vec(),
            values: z,
            perm_inv: f.perm_inv.clone(),
        }
    }

    /// `(A^-1)_ab` of original unknowns a and b, if it lies on the pattern.
    pub fn get(&self, a: usize, b: usize) -> Option<f64> {
        let (i, j) = (self.perm_inv[a], self.perm_inv[b]);
        let (r, c) = if i >= j { (i, j) } else { (j, i) };
        let start = self.col_ptr[c];
        let rows = &self.row_idx[start..self.col_ptr[c + 1]];
        rows.binary_search(&r).ok().map(|p| self.values[start + p])
    }
}

#[cfg(test)]
mod tests {
    use super::super::sparse::SparseSpd;
    use super::*;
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
        let z = SelectedInverse::new(&spd.factor());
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
        // And the solve agrees with the dense inverse.
        let mut b: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let want = &inv * DMatrix::from_column_slice(n, 1, &b);
        spd.solve(&mut b);
        assert!((DMatrix::from_column_slice(n, 1, &b) - want).amax() < 1e-12);
        // Pivots of an SPD matrix are positive.
        assert!(spd.pivots().iter().all(|d| *d > 0.0));
    }
}
