//! Parquet output (`--format parquet`): the sample table streamed in row groups, its state
//! columns FLOAT in an f32 run and DOUBLE in an f64 one, and any other table (summary, map)
//! converted from its CSV rows with each column typed by its values (integer, number, boolean
//! or text; an empty field is a null), so that a Parquet file holds the columns and values the
//! CSV would, parsed.

use super::atomic::AtomicFile;
use super::csv::ParamColumns;
use super::samples::{SampleColumns, poincare_header};
use crate::error::{Error, Result};
use crate::integrate::ensemble::{Precision, Schedule};
use crate::model::equations::{DIM, State};
use parquet::data_type::{BoolType, ByteArray, ByteArrayType, DoubleType, FloatType, Int64Type};
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::parser::parse_message_type;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The file format of the sample, summary and map tables.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Format {
    /// CSV, or Parquet when the samples would take more than 1 GiB as CSV.
    Auto,
    Csv,
    Parquet,
}

/// Above this many bytes of poincare.csv, `--format auto` writes Parquet.
pub const AUTO_PARQUET_BYTES: u64 = 1 << 30;

impl Format {
    /// Csv or Parquet: `auto` decided by the CSV size the run's samples would have.
    pub fn resolve(self, csv_bytes: u64) -> Format {
        match self {
            Format::Auto if csv_bytes > AUTO_PARQUET_BYTES => Format::Parquet,
            Format::Auto => Format::Csv,
            f => f,
        }
    }

    pub fn ext(self) -> &'static str {
        if self == Format::Parquet {
            "parquet"
        } else {
            "csv"
        }
    }
}

/// Rows per row group of the sample table (a few MB per column: bounded memory, and large
/// enough for fast scans); small in unit tests, so that they cross group boundaries quickly.
const ROW_GROUP: usize = if cfg!(test) { 1000 } else { 1 << 20 };

fn parquet_error(path: &Path, e: parquet::errors::ParquetError) -> Error {
    Error::io(path, std::io::Error::other(e))
}

fn props() -> Arc<WriterProperties> {
    // Snappy: what pandas, polars and Spark write by default, fast to decode.
    Arc::new(
        WriterProperties::builder()
            .set_compression(parquet::basic::Compression::SNAPPY)
            .build(),
    )
}

/// poincare.parquet, written row group by row group as instances arrive.
pub struct SamplesParquet {
    writer: SerializedFileWriter<AtomicFile>,
    path: PathBuf,
    f32: bool,
    cols: ParamColumns,
    buf: SampleColumns,
    pub rows: u64,
}

impl SamplesParquet {
    pub fn create(dir: &Path, precision: Precision, cols: ParamColumns) -> Result<Self> {
        let f32 = precision == Precision::F32;
        let file = AtomicFile::create(dir, "poincare.parquet")?;
        let path = file.path().to_path_buf();
        let header = poincare_header(&cols);
        let fields: Vec<String> = header
            .iter()
            .enumerate()
            .map(|(k, name)| {
                let ty = match (*name, k >= header.len() - DIM) {
                    ("ic" | "n", _) => "INT64",
                    (_, true) if f32 => "FLOAT",
                    _ => "DOUBLE",
                };
                format!("REQUIRED {ty} {name};")
            })
            .collect();
        let schema = parse_message_type(&format!("message poincare {{ {} }}", fields.join(" ")))
            .map_err(|e| parquet_error(&path, e))?;
        let writer = SerializedFileWriter::new(file, Arc::new(schema), props())
            .map_err(|e| parquet_error(&path, e))?;
        Ok(SamplesParquet {
            writer,
            path,
            f32,
            buf: SampleColumns::new(cols.names.len()),
            cols,
            rows: 0,
        })
    }

    /// The rows of one instance (speed rad/s, IC, parameter cell) with samples `samples`.
    pub fn write_instance(
        &mut self,
        omega: f64,
        ic: u32,
        cell: u32,
        samples: &[State<f64>],
        sched: &Schedule,
    ) -> Result<()> {
        for (n, s) in samples.iter().enumerate() {
            self.buf
                .push(omega, ic, self.cols.cell_values(cell), n, s, sched);
            self.rows += 1;
            if self.buf.omega.len() >= ROW_GROUP {
                self.flush()?;
            }
        }
        Ok(())
    }

    fn flush(&mut self) -> Result<()> {
        if self.buf.omega.is_empty() {
            return Ok(());
        }
        let b = std::mem::replace(&mut self.buf, SampleColumns::new(self.cols.names.len()));
        let path = self.path.clone();
        let err = |e| parquet_error(&path, e);
        let mut rg = self.writer.next_row_group().map_err(err)?;
        let mut k = 0;
        while let Some(mut col) = rg.next_column().map_err(err)? {
            // Column order: omega, ic, params…, n, t, states.
            let np = b.params.len();
            match k {
                0 => col
                    .typed::<DoubleType>()
                    .write_batch(&b.omega, None, None)
                    .map(|_| ()),
                1 => col
                    .typed::<Int64Type>()
                    .write_batch(&b.ic, None, None)
                    .map(|_| ()),
                k if k < 2 + np => col
                    .typed::<DoubleType>()
                    .write_batch(&b.params[k - 2], None, None)
                    .map(|_| ()),
                k if k == 2 + np => col
                    .typed::<Int64Type>()
                    .write_batch(&b.n, None, None)
                    .map(|_| ()),
                k if k == 3 + np => col
                    .typed::<DoubleType>()
                    .write_batch(&b.t, None, None)
                    .map(|_| ()),
                k => {
                    let s = &b.state[k - 4 - np];
                    if self.f32 {
                        let v: Vec<f32> = s.iter().map(|x| *x as f32).collect();
                        col.typed::<FloatType>()
                            .write_batch(&v, None, None)
                            .map(|_| ())
                    } else {
                        col.typed::<DoubleType>()
                            .write_batch(s, None, None)
                            .map(|_| ())
                    }
                }
            }
            .map_err(err)?;
            col.close().map_err(err)?;
            k += 1;
        }
        rg.close().map_err(err)?;
        Ok(())
    }

    pub fn commit(mut self) -> Result<PathBuf> {
        self.flush()?;
        let path = self.path.clone();
        let file = self
            .writer
            .into_inner()
            .map_err(|e| parquet_error(&path, e))?;
        file.commit()
    }
}

/// Writes table `stem` as `stem.csv`, or as `stem.parquet` with the same columns and values.
pub fn write_as(
    dir: &Path,
    stem: &str,
    format: Format,
    header: &str,
    rows: impl IntoIterator<Item = String>,
) -> Result<PathBuf> {
    match format {
        Format::Parquet => write_table(dir, stem, header, &rows.into_iter().collect::<Vec<_>>()),
        _ => super::csv::write_csv(dir, &format!("{stem}.csv"), header, rows),
    }
}

/// A column's type, from its CSV fields.
#[derive(Clone, Copy, PartialEq, Debug)]
enum Kind {
    Int,
    Number,
    Bool,
    Text,
}

/// Columns that hold counts and labels: INT64. Every other numeric column is DOUBLE even when
/// its values happen to be whole (a speed grid 2000:2100:5 prints `2000`), so that a column
/// has one type in every run.
const INTEGER_COLUMNS: [&str; 7] = [
    "ic",
    "n",
    "period",
    "pieces",
    "lyapunov_revs",
    "attractor",
    "attractors",
];

fn kind_of(name: &str, fields: &[&str]) -> Kind {
    let present: Vec<&&str> = fields.iter().filter(|f| !f.is_empty()).collect();
    if INTEGER_COLUMNS.contains(&name) && present.iter().all(|f| f.parse::<i64>().is_ok()) {
        Kind::Int
    } else if present.iter().all(|f| f.parse::<f64>().is_ok()) {
        Kind::Number
    } else if present.iter().all(|f| **f == "true" || **f == "false") {
        Kind::Bool
    } else {
        Kind::Text
    }
}

/// Writes `dir/<stem>.parquet` from a CSV table's header and rows (comma-separated, no field
/// holding a comma): one row group, each column OPTIONAL and typed by its fields.
pub fn write_table(dir: &Path, stem: &str, header: &str, rows: &[String]) -> Result<PathBuf> {
    let names: Vec<&str> = header.split(',').collect();
    let cells: Vec<Vec<&str>> = rows.iter().map(|r| r.split(',').collect()).collect();
    let column = |c: usize| -> Vec<&str> {
        cells
            .iter()
            .map(|r| r.get(c).copied().unwrap_or(""))
            .collect()
    };
    let kinds: Vec<Kind> = (0..names.len())
        .map(|c| kind_of(names[c], &column(c)))
        .collect();
    let fields: Vec<String> = names
        .iter()
        .zip(&kinds)
        .map(|(n, k)| {
            let ty = match k {
                Kind::Int => "INT64",
                Kind::Number => "DOUBLE",
                Kind::Bool => "BOOLEAN",
                Kind::Text => "BYTE_ARRAY",
            };
            let logical = if *k == Kind::Text { " (UTF8)" } else { "" };
            format!("OPTIONAL {ty} {n}{logical};")
        })
        .collect();
    let file = AtomicFile::create(dir, &format!("{stem}.parquet"))?;
    let path = file.path().to_path_buf();
    let err = |e| parquet_error(&path, e);
    let schema =
        parse_message_type(&format!("message {stem} {{ {} }}", fields.join(" "))).map_err(err)?;
    let mut writer = SerializedFileWriter::new(file, Arc::new(schema), props()).map_err(err)?;
    let mut rg = writer.next_row_group().map_err(err)?;
    let mut c = 0;
    while let Some(mut col) = rg.next_column().map_err(err)? {
        let fields = column(c);
        let defs: Vec<i16> = fields.iter().map(|f| i16::from(!f.is_empty())).collect();
        let present = fields.iter().filter(|f| !f.is_empty());
        match kinds[c] {
            Kind::Int => col.typed::<Int64Type>().write_batch(
                &present
                    .map(|f| f.parse().expect("typed"))
                    .collect::<Vec<i64>>(),
                Some(&defs),
                None,
            ),
            Kind::Number => col.typed::<DoubleType>().write_batch(
                &present
                    .map(|f| f.parse().expect("typed"))
                    .collect::<Vec<f64>>(),
                Some(&defs),
                None,
            ),
            Kind::Bool => col.typed::<BoolType>().write_batch(
                &present.map(|f| *f == "true").collect::<Vec<bool>>(),
                Some(&defs),
                None,
            ),
            Kind::Text => col.typed::<ByteArrayType>().write_batch(
                &present
                    .map(|f| ByteArray::from(*f))
                    .collect::<Vec<ByteArray>>(),
                Some(&defs),
                None,
            ),
        }
        .map_err(err)?;
        col.close().map_err(err)?;
        c += 1;
    }
    rg.close().map_err(err)?;
    writer.into_inner().map_err(err)?.commit()
}

#[cfg(test)]
mod tests {
    use super::*;
    use parquet::file::reader::{FileReader, SerializedFileReader};
    use parquet::record::Field;

    /// Every row of a Parquet file as its fields.
    fn read(path: &Path) -> Vec<Vec<Field>> {
        let r = SerializedFileReader::new(std::fs::File::open(path).unwrap()).unwrap();
        r.get_row_iter(None)
            .unwrap()
            .map(|row| {
                row.unwrap()
                    .get_column_iter()
                    .map(|(_, f)| f.clone())
                    .collect()
            })
            .collect()
    }

    #[test]
    fn a_table_keeps_its_columns_values_and_nulls() {
        let dir = tempfile::tempdir().unwrap();
        // A whole-number speed column stays DOUBLE; only the count columns are INT64.
        let rows = vec![
            "2000,0,period-2,1e-7,true,".to_string(),
            "2005,1,quasi-periodic,,false,3".to_string(),
        ];
        let p = write_table(
            dir.path(),
            "summary",
            "omega_rad_s,ic,motion,a_m,agree,attractors",
            &rows,
        )
        .unwrap();
        let got = read(&p);
        assert_eq!(
            got[0],
            vec![
                Field::Double(2000.0),
                Field::Long(0),
                Field::Str("period-2".into()),
                Field::Double(1e-7),
                Field::Bool(true),
                Field::Null
            ]
        );
        assert_eq!(
            got[1],
            vec![
                Field::Double(2005.0),
                Field::Long(1),
                Field::Str("quasi-periodic".into()),
                Field::Null,
                Field::Bool(false),
                Field::Long(3)
            ]
        );
    }

    #[test]
    fn samples_round_trip_in_both_precisions_across_row_groups() {
        let dir = tempfile::tempdir().unwrap();
        let sched = Schedule {
            steps_per_rev: 256,
            transient_revs: 5,
            record_revs: 3,
        };
        let cols = ParamColumns {
            names: vec!["e_m"],
            values: vec![vec![2e-6], vec![4e-6]],
        };
        let s: State<f64> = std::array::from_fn(|c| (c as f64 + 0.1) * 1.234567890123e-6);
        for p in [Precision::F32, Precision::F64] {
            let sub = dir.path().join(format!("{p:?}"));
            std::fs::create_dir_all(&sub).unwrap();
            let mut w = SamplesParquet::create(&sub, p, cols.clone()).unwrap();
            // Past one row group, so that the groups' boundary is crossed.
            let many = vec![s; ROW_GROUP / 2 + 7];
            w.write_instance(2000.0, 0, 1, &many, &sched).unwrap();
            w.write_instance(2001.0, 3, 0, &many, &sched).unwrap();
            let path = w.commit().unwrap();
            let rows = read(&path);
            assert_eq!(rows.len(), 2 * many.len());
            let last = rows.last().unwrap();
            assert_eq!(
                &last[..4],
                &[
                    Field::Double(2001.0),
                    Field::Long(3),
                    Field::Double(2e-6),
                    Field::Long(many.len() as i64 - 1)
                ]
            );
            match p {
                Precision::F32 => assert_eq!(last[5], Field::Float(s[0] as f32)),
                Precision::F64 => assert_eq!(last[5], Field::Double(s[0])),
            }
        }
    }
}
