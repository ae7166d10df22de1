//! A square matrix over a model's parameters (covariance, correlation), sized by the model kind.

use std::fmt;
use std::ops::{Index, IndexMut};

use serde::de::{self, SeqAccess, Visitor};
use serde::ser::SerializeTuple;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// A square `n × n` matrix of `f64`, row-major; `m[i][j]` is row `i`, column `j`.
///
/// Files write it as `n` rows of `n` numbers, exactly as a fixed-size `[[f64; n]; n]` would be
/// written (JSON arrays of arrays, RON tuples of tuples), so a file of the nine-parameter model
/// reads and writes the same bytes whatever the matrix type behind it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ParameterMatrix {
    n: usize,
    data: Vec<f64>,
}

impl ParameterMatrix {
    /// The `n × n` zero matrix.
    pub fn zeros(n: usize) -> Self {
        ParameterMatrix {
            n,
            data: vec![0.0; n * n],
        }
    }

    /// The matrix whose entry `(i, j)` is `f(i, j)`.
    pub fn from_fn(n: usize, mut f: impl FnMut(usize, usize) -> f64) -> Self {
        let mut m = Self::zeros(n);
        for i in 0..n {
            for j in 0..n {
                m.data[i * n + j] = f(i, j);
            }
        }
        m
    }

    /// The matrix of the rows of a fixed-size array.
    pub fn from_array<const N: usize>(a: &[[f64; N]; N]) -> Self {
        Self::from_fn(N, |i, j| a[i][j])
    }

    /// The number of rows (= columns).
    pub fn dim(&self) -> usize {
        self.n
    }

    /// The rows, in order.
    pub fn rows(&self) -> impl ExactSizeIterator<Item = &[f64]> {
        // `max(1)`: a 0 × 0 matrix has no data, and `chunks_exact(0)` is not allowed.
        self.data.chunks_exact(self.n.max(1)).take(self.n)
    }

    /// The rows, mutable.
    pub fn rows_mut(&mut self) -> impl ExactSizeIterator<Item = &mut [f64]> {
        let n = self.n;
        self.data.chunks_exact_mut(n.max(1)).take(n)
    }

    /// The diagonal.
    pub fn diagonal(&self) -> Vec<f64> {
        (0..self.n).map(|i| self[i][i]).collect()
    }

    /// Every entry mapped by `f`.
    pub fn map(&self, f: impl Fn(f64) -> f64) -> Self {
        ParameterMatrix {
            n: self.n,
            data: self.data.iter().map(|&v| f(v)).collect(),
        }
    }

    /// The matrix as a fixed-size array, when it is `N × N`.
    pub fn to_array<const N: usize>(&self) -> Option<[[f64; N]; N]> {
        (self.n == N).then(|| std::array::from_fn(|i| std::array::from_fn(|j| self[i][j])))
    }
}

impl Index<usize> for ParameterMatrix {
    type Output = [f64];
    fn index(&self, row: usize) -> &[f64] {
        &self.data[row * self.n..(row + 1) * self.n]
    }
}

impl IndexMut<usize> for ParameterMatrix {
    fn index_mut(&mut self, row: usize) -> &mut [f64] {
        &mut self.data[row * self.n..(row + 1) * self.n]
    }
}

/// One row, written as a tuple of its entries.
struct Row<'a>(&'a [f64]);

impl Serialize for Row<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut t = s.serialize_tuple(self.0.len())?;
        for v in self.0 {
            t.serialize_element(v)?;
        }
        t.end()
    }
}

impl Serialize for ParameterMatrix {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut t = s.serialize_tuple(self.n)?;
        for row in self.rows() {
            t.serialize_element(&Row(row))?;
        }
        t.end()
    }
}

/// The largest matrix a file may hold: far beyond any model, small enough that a hostile file
/// cannot ask for much memory.
const MAX_DIM: usize = 64;

struct RowOwned(Vec<f64>);

impl<'de> Deserialize<'de> for RowOwned {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RowOwned;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a row of numbers")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<RowOwned, A::Error> {
                let mut row = Vec::new();
                while let Some(v) = seq.next_element::<f64>()? {
                    if row.len() == MAX_DIM {
                        return Err(de::Error::invalid_length(
                            MAX_DIM + 1,
                            &"at most 64 entries",
                        ));
                    }
                    row.push(v);
                }
                Ok(RowOwned(row))
            }
        }
        d.deserialize_tuple(MAX_DIM, V)
    }
}

impl<'de> Deserialize<'de> for ParameterMatrix {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = ParameterMatrix;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a square matrix (rows of equal length, as many as each row has)")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<ParameterMatrix, A::Error> {
                let mut data = Vec::new();
                let mut rows = 0usize;
                let mut width = None;
                while let Some(RowOwned(row)) = seq.next_element()? {
                    if *width.get_or_insert(row.len()) != row.len() || rows == MAX_DIM {
                        return Err(de::Error::invalid_length(row.len(), &self));
                    }
                    data.extend(row);
                    rows += 1;
                }
                if width.unwrap_or(0) != rows {
                    return Err(de::Error::invalid_length(rows, &self));
                }
                Ok(ParameterMatrix { n: rows, data })
            }
        }
        d.deserialize_tuple(MAX_DIM, V)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    // Exact values copied, not computed: equality is the point.
    #[allow(clippy::float_cmp)]
    fn indexing_is_row_major_and_round_trips_an_array() {
        let a: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| (3 * i + j) as f64));
        let m = ParameterMatrix::from_array(&a);
        assert_eq!(m.dim(), 3);
        assert_eq!(m[1][2], 5.0);
        assert_eq!(m.to_array::<3>(), Some(a));
        assert_eq!(m.to_array::<4>(), None);
        assert_eq!(m.diagonal(), vec![0.0, 4.0, 8.0]);
    }

    #[test]
    fn files_see_the_fixed_size_arrays_bytes() {
        let a: [[f64; 2]; 2] = [[1.0, 0.25], [0.25, 1.0]];
        let m = ParameterMatrix::from_array(&a);
        assert_eq!(
            serde_json::to_string(&m).unwrap(),
            serde_json::to_string(&a).unwrap()
        );
        let pretty = ron::ser::PrettyConfig::default();
        assert_eq!(
            ron::ser::to_string_pretty(&m, pretty.clone()).unwrap(),
            ron::ser::to_string_pretty(&a, pretty).unwrap()
        );
        let text = ron::to_string(&a).unwrap();
        assert_eq!(ron::from_str::<ParameterMatrix>(&text).unwrap(), m);
        let back: ParameterMatrix = serde_json::from_str("[[1,0.25],[0.25,1]]").unwrap();
        assert_eq!(back, m);
    }

    #[test]
    fn a_matrix_that_is_not_square_is_refused() {
        for text in ["[[1,2],[3]]", "[[1,2],[3,4],[5,6]]", "[[1,2,3]]"] {
            assert!(
                serde_json::from_str::<ParameterMatrix>(text).is_err(),
                "{text}"
            );
        }
        assert_eq!(
            serde_json::from_str::<ParameterMatrix>("[]").unwrap().dim(),
            0
        );
    }
}
