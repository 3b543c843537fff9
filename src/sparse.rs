//! A plain compressed-sparse-row matrix: what the operator assembly produces and the solvers take.

/// CSR matrix with `usize` indices; row `i` holds `indices[indptr[i]..indptr[i + 1]]`.
#[derive(Clone, Debug, PartialEq)]
pub struct CsrMatrix {
    pub nrows: usize,
    pub ncols: usize,
    pub indptr: Vec<usize>,
    pub indices: Vec<usize>,
    pub data: Vec<f64>,
}

impl CsrMatrix {
    /// A matrix with the given pattern and zero values.
    pub fn with_pattern(ncols: usize, indptr: Vec<usize>, indices: Vec<usize>) -> CsrMatrix {
        let data = vec![0.0; indices.len()];
        CsrMatrix { nrows: indptr.len() - 1, ncols, indptr, indices, data }
    }

    /// `(columns, values)` of row `i`.
    pub fn row(&self, i: usize) -> (&[usize], &[f64]) {
        let span = self.indptr[i]..self.indptr[i + 1];
        (&self.indices[span.clone()], &self.data[span])
    }

    /// y = A x.
    pub fn matvec(&self, x: &[f64]) -> Vec<f64> {
        (0..self.nrows)
            .map(|i| {
                let (cols, vals) = self.row(i);
                cols.iter().zip(vals).map(|(&j, &v)| v * x[j]).sum()
            })
            .collect()
    }

    /// Disjoint mutable value slices, one per row, for filling rows in parallel.
    pub fn rows_mut(&mut self) -> Vec<&mut [f64]> {
        split_rows_mut(&mut self.data, &self.indptr, 1)
    }
}

/// Split `data` (holding `width` values per stored entry) into one mutable slice per CSR row.
pub fn split_rows_mut<'a>(data: &'a mut [f64], indptr: &[usize], width: usize) -> Vec<&'a mut [f64]> {
    let mut rest = data;
    let mut rows = Vec::with_capacity(indptr.len().saturating_sub(1));
    for w in indptr.windows(2) {
        let (row, tail) = rest.split_at_mut((w[1] - w[0]) * width);
        rows.push(row);
        rest = tail;
    }
    rows
}
