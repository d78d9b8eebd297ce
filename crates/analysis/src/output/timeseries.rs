//! The time series of `gearpair simulate` (one row per output time, one column per field
//! of [`Outputs`] in declaration order) as CSV or as a NumPy `.npy` file.
//!
//! The columns are taken from the struct through serde once per file, so a new field of
//! `Outputs` becomes a column without a list to keep in step; each row is then written
//! with plain field reads: no allocation and no serde per value.

use super::number::NumberBuffer;
use crate::variables::{VARIABLES, values, variable};
use gearpair_core::outputs::{OUTPUTS, OutputKind};
use gearpair_core::simulator::Outputs;
use std::io::{self, Seek, Write};
use std::path::Path;

/// File format of a time series, chosen by the file extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeSeriesFormat {
    /// Text, one header line; `.csv`, `.txt`, `.dat` or no extension (e.g. /dev/stdout).
    Csv,
    /// NumPy `.npy` version 1.0: a one-dimensional structured array, one record per row,
    /// fields named like the CSV columns, little-endian `f8` (counters `u8`, the contact
    /// code `i8`). `numpy.load(path)` reads it; `pandas.DataFrame(numpy.load(path))`
    /// gives the same table as `pandas.read_csv` of the CSV.
    Npy,
}

impl TimeSeriesFormat {
    /// The format for `path`, or a message naming the extension and the choices.
    pub fn for_path(path: &Path) -> Result<TimeSeriesFormat, String> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        match ext.as_deref() {
            None | Some("csv" | "txt" | "dat") => Ok(TimeSeriesFormat::Csv),
            Some("npy") => Ok(TimeSeriesFormat::Npy),
            Some(other) => Err(format!(
                "unsupported format `.{other}` of {}: the time series is written as .csv (text) or .npy (NumPy)",
                path.display()
            )),
        }
    }
}

/// How a column is stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum ColumnKind {
    Float,
    /// A counter (`contact_losses`, `back_flank_impacts`).
    Count,
    /// The contact state as its code 1 / 0 / −1.
    Code,
}

/// One column: an `Outputs` field.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Column {
    pub(crate) name: &'static str,
    pub(crate) kind: ColumnKind,
    /// Position of the variable in [`values`].
    index: usize,
}

fn index_of(name: &str) -> usize {
    VARIABLES
        .iter()
        .position(|v| v.name == name)
        .unwrap_or_else(|| unreachable!("columns are made from variables"))
}

impl Column {
    /// The column's value in `o` (SI; the contact state as its code).
    #[cfg(test)]
    pub(crate) fn get(&self, o: &Outputs) -> f64 {
        values(o)[self.index]
    }

    /// The NumPy type string of the column.
    pub(crate) fn npy_type(&self) -> &'static str {
        match self.kind {
            ColumnKind::Float => "<f8",
            ColumnKind::Count => "<u8",
            ColumnKind::Code => "<i8",
        }
    }
}

/// The columns of a time series: the core's outputs in table order, each with the accessor
/// of the response variable of the same name. `template` is any record (unused; kept so
/// that callers need not change).
pub(crate) fn columns(_template: &Outputs) -> Vec<Column> {
    OUTPUTS
        .iter()
        .enumerate()
        .map(|(index, o)| Column {
            name: o.name,
            kind: match o.kind {
                OutputKind::Real => ColumnKind::Float,
                OutputKind::Count => ColumnKind::Count,
                OutputKind::Contact => ColumnKind::Code,
            },
            index,
        })
        .collect()
}

/// CSV rows of `Outputs`: the header is the column names, floats in the shortest
/// round-trip form of [`super::number`], counters and the contact code as integers.
pub struct CsvTimeSeries<W: Write> {
    out: csv::Writer<W>,
    /// The row being assembled, reused (see `write`).
    line: Vec<u8>,
    columns: Vec<Column>,
    number: NumberBuffer,
    integer: itoa::Buffer,
    rows: u64,
}

impl<W: Write> CsvTimeSeries<W> {
    /// Writes the header. The csv writer buffers 1 MiB, so `out` needs no buffer of its
    /// own.
    pub fn new(out: W, template: &Outputs) -> io::Result<Self> {
        let columns = columns(template);
        let mut out = csv::WriterBuilder::new()
            .buffer_capacity(1 << 20)
            // Every field is a column name or a number formatted here (digits, `.`, `-`,
            // `e`, `NaN`, `inf`), none of which needs quotes: skip the per-field scan.
            .quote_style(csv::QuoteStyle::Never)
            // A row reaches the writer as one field (see `write`), the header as many.
            .flexible(true)
            .from_writer(out);
        out.write_record(columns.iter().map(|c| c.name))?;
        Ok(CsvTimeSeries {
            out,
            line: Vec::with_capacity(32 * columns.len()),
            columns,
            number: NumberBuffer::new(),
            integer: itoa::Buffer::new(),
            rows: 0,
        })
    }

    /// One row. The fields are joined here and handed to the csv writer as one unquoted
    /// field: they are numbers, which never need quotes, and csv's per-field path (its
    /// state machine, or a ByteRecord copied twice) took a third of the writing time.
    pub fn write(&mut self, o: &Outputs) -> io::Result<()> {
        self.line.clear();
        let all = values(o);
        for (i, c) in self.columns.iter().enumerate() {
            if i > 0 {
                self.line.push(b',');
            }
            let v = all[c.index];
            let text = match c.kind {
                ColumnKind::Float => self.number.format(v),
                // Counters and codes are whole numbers stored exactly in an f64 (below 2^53).
                ColumnKind::Count | ColumnKind::Code => self.integer.format(v as i64),
            };
            self.line.extend_from_slice(text.as_bytes());
        }
        self.out.write_field(&self.line)?;
        self.out.write_record(None::<&[u8]>)?;
        self.rows += 1;
        Ok(())
    }

    /// Flushes and hands back the underlying writer.
    pub fn finish(self) -> io::Result<W> {
        self.out.into_inner().map_err(|e| e.into_error())
    }
}

/// A row for npyz: the wrapper keeps the `npyz::Serialize` impl local to this crate (an
/// impl on `Outputs` itself would break when the analysis moves to its own crate).
pub(crate) struct OutputsRow(pub Outputs);

/// Writes one record in the field order of the dtype it was made for.
pub(crate) struct OutputsRowWriter {
    columns: Vec<Column>,
}

impl npyz::TypeWrite for OutputsRowWriter {
    type Value = OutputsRow;
    fn write_one<W: Write>(&self, mut w: W, row: &OutputsRow) -> io::Result<()> {
        // One record is at most a few hundred bytes: assemble it on the stack, then one
        // write, instead of a call into the buffered writer per field.
        let mut record = [0u8; 8 * 64];
        let all = values(&row.0);
        let mut chunks = self.columns.chunks(64);
        for chunk in &mut chunks {
            for (c, slot) in chunk.iter().zip(record.chunks_exact_mut(8)) {
                let v = all[c.index];
                let bytes = match c.kind {
                    ColumnKind::Float => v.to_le_bytes(),
                    ColumnKind::Count => (v as u64).to_le_bytes(),
                    ColumnKind::Code => (v as i64).to_le_bytes(),
                };
                slot.copy_from_slice(&bytes);
            }
            w.write_all(&record[..8 * chunk.len()])?;
        }
        Ok(())
    }
}

impl npyz::Serialize for OutputsRow {
    type TypeWriter = OutputsRowWriter;

    /// Accepts a structured dtype whose fields are outputs, each stored as `<f8`, `<u8`
    /// or `<i8` (what [`npy_dtype`] makes, in any order or subset).
    fn writer(dtype: &npyz::DType) -> Result<OutputsRowWriter, npyz::DTypeError> {
        let npyz::DType::Record(fields) = dtype else {
            return Err(npyz::DTypeError::custom(
                "an Outputs row is a structured record",
            ));
        };
        let columns = fields
            .iter()
            .map(|f| {
                let var = *variable(&f.name).ok_or_else(|| {
                    npyz::DTypeError::custom(format!("no output called `{}`", f.name))
                })?;
                let type_str = match &f.dtype {
                    npyz::DType::Plain(t) => t.to_string(),
                    other => other.descr(),
                };
                let kind = match type_str.as_str() {
                    "<f8" => ColumnKind::Float,
                    "<u8" => ColumnKind::Count,
                    "<i8" => ColumnKind::Code,
                    other => {
                        return Err(npyz::DTypeError::custom(format!(
                            "field `{}` has type {other}; outputs are written as <f8, <u8 or <i8",
                            f.name
                        )));
                    }
                };
                Ok(Column {
                    name: var.name,
                    kind,
                    index: index_of(var.name),
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(OutputsRowWriter { columns })
    }
}

/// The structured dtype of a time-series record.
pub(crate) fn npy_dtype(columns: &[Column]) -> npyz::DType {
    npyz::DType::Record(
        columns
            .iter()
            .map(|c| npyz::Field {
                name: c.name.to_string(),
                dtype: npyz::DType::Plain(
                    c.npy_type()
                        .parse()
                        .unwrap_or_else(|_| unreachable!("a valid type string")),
                ),
            })
            .collect(),
    )
}

/// `.npy` rows of `Outputs`. The row count is filled into the header when the file is
/// finished (npyz seeks back), so an interrupted run still gives a valid file.
pub struct NpyTimeSeries<W: Write + Seek> {
    out: npyz::NpyWriter<OutputsRow, W>,
    columns: usize,
    rows: u64,
}

impl<W: Write + Seek> NpyTimeSeries<W> {
    pub fn new(out: W, template: &Outputs) -> io::Result<Self> {
        use npyz::WriterBuilder;
        let cols = columns(template);
        let out = npyz::WriteOptions::new()
            .dtype(npy_dtype(&cols))
            .writer(out)
            .begin_1d()?;
        Ok(NpyTimeSeries {
            out,
            columns: cols.len(),
            rows: 0,
        })
    }

    pub fn write(&mut self, o: &Outputs) -> io::Result<()> {
        self.out.push(&OutputsRow(*o))?;
        self.rows += 1;
        Ok(())
    }

    /// Writes the row count into the header and flushes.
    pub fn finish(self) -> io::Result<()> {
        self.out.finish()
    }
}

/// A time series in either format.
pub enum TimeSeriesWriter<W: Write + Seek> {
    /// Boxed: the csv writer's state is four times the size of the npy one.
    Csv(Box<CsvTimeSeries<W>>),
    Npy(NpyTimeSeries<io::BufWriter<W>>),
}

impl<W: Write + Seek> TimeSeriesWriter<W> {
    pub fn new(format: TimeSeriesFormat, out: W, template: &Outputs) -> io::Result<Self> {
        Ok(match format {
            TimeSeriesFormat::Csv => {
                TimeSeriesWriter::Csv(Box::new(CsvTimeSeries::new(out, template)?))
            }
            TimeSeriesFormat::Npy => TimeSeriesWriter::Npy(NpyTimeSeries::new(
                io::BufWriter::with_capacity(1 << 20, out),
                template,
            )?),
        })
    }

    pub fn write(&mut self, o: &Outputs) -> io::Result<()> {
        match self {
            TimeSeriesWriter::Csv(w) => w.write(o),
            TimeSeriesWriter::Npy(w) => w.write(o),
        }
    }

    pub fn rows(&self) -> u64 {
        match self {
            TimeSeriesWriter::Csv(w) => w.rows,
            TimeSeriesWriter::Npy(w) => w.rows,
        }
    }

    pub fn columns(&self) -> usize {
        match self {
            TimeSeriesWriter::Csv(w) => w.columns.len(),
            TimeSeriesWriter::Npy(w) => w.columns,
        }
    }

    /// Completes the file (flushes; for `.npy` writes the row count).
    pub fn finish(self) -> io::Result<()> {
        match self {
            TimeSeriesWriter::Csv(w) => w.finish().map(drop),
            TimeSeriesWriter::Npy(w) => w.finish(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use gearpair_core::{Contact, Params, Simulator};
    use std::io::Cursor;

    fn records() -> Vec<Outputs> {
        let mut sim = Simulator::new(Params::default()).unwrap();
        let mut v = vec![sim.outputs()];
        for k in 1..=20 {
            sim.advance_to(k as f64 * 1e-4).unwrap();
            v.push(sim.outputs());
        }
        // Every contact code and a counter that is not zero.
        v[3].contact = Contact::Back;
        v[4].contact = Contact::Separated;
        v[5].contact_losses = 7;
        v
    }

    #[test]
    fn columns_follow_the_struct_and_its_types() {
        let o = records()[0];
        let cols = columns(&o);
        let json = serde_json::to_value(o).unwrap();
        let names: Vec<&str> = json
            .as_object()
            .unwrap()
            .keys()
            .map(String::as_str)
            .collect();
        assert_eq!(cols.iter().map(|c| c.name).collect::<Vec<_>>(), names);
        assert_eq!(cols[0].name, "time");
        let kind = |n: &str| cols.iter().find(|c| c.name == n).unwrap().kind;
        assert_eq!(kind("contact"), ColumnKind::Code);
        assert_eq!(kind("contact_losses"), ColumnKind::Count);
        assert_eq!(kind("back_flank_impacts"), ColumnKind::Count);
        assert_eq!(kind("dte"), ColumnKind::Float);
    }

    #[test]
    fn csv_round_trips_every_value() {
        let rows = records();
        let mut w = CsvTimeSeries::new(Vec::new(), &rows[0]).unwrap();
        for o in &rows {
            w.write(o).unwrap();
        }
        assert_eq!(w.rows, rows.len() as u64);
        let text = String::from_utf8(w.finish().unwrap()).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let cols = columns(&rows[0]);
        assert_eq!(header, cols.iter().map(|c| c.name).collect::<Vec<_>>());
        let mut n = 0;
        for (line, o) in lines.zip(&rows) {
            let cells: Vec<&str> = line.split(',').collect();
            assert_eq!(cells.len(), cols.len());
            for (cell, c) in cells.iter().zip(&cols) {
                let v: f64 = cell.parse().unwrap();
                assert_eq!(v.to_bits(), c.get(o).to_bits(), "{} = {cell}", c.name);
                if c.kind != ColumnKind::Float {
                    assert!(!cell.contains(['.', 'e']), "{}: {cell}", c.name);
                }
            }
            n += 1;
        }
        assert_eq!(n, rows.len());
        // Spot checks of the format: t = 0 is `0`, the contact codes are integers.
        let row0: Vec<&str> = text.lines().nth(1).unwrap().split(',').collect();
        assert_eq!(row0[0], "0");
        let i_contact = header.iter().position(|h| *h == "contact").unwrap();
        let codes: Vec<&str> = text
            .lines()
            .skip(1)
            .map(|l| l.split(',').nth(i_contact).unwrap())
            .collect();
        assert!(codes.contains(&"-1") && codes.contains(&"0") && codes.contains(&"1"));
    }

    /// Reads the header and records of a `.npy` written here, independently of npyz's
    /// writer (the layout of the NumPy format 1.0 specification).
    fn parse_npy(bytes: &[u8]) -> (String, Vec<u8>) {
        assert_eq!(&bytes[..6], b"\x93NUMPY");
        assert_eq!((bytes[6], bytes[7]), (1, 0), "version 1.0");
        let len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        assert_eq!((10 + len) % 64, 0, "header padded to 64 bytes");
        let header = std::str::from_utf8(&bytes[10..10 + len])
            .unwrap()
            .to_string();
        assert!(header.ends_with('\n'));
        (header, bytes[10 + len..].to_vec())
    }

    #[test]
    fn npy_holds_the_records_bit_for_bit() {
        let rows = records();
        let cols = columns(&rows[0]);
        // finish() consumes the writer: it writes into a borrowed buffer.
        let mut out = Vec::new();
        {
            let mut w = NpyTimeSeries::new(Cursor::new(&mut out), &rows[0]).unwrap();
            for o in &rows {
                w.write(o).unwrap();
            }
            w.finish().unwrap();
        }
        let (header, data) = parse_npy(&out);
        assert!(header.contains("'fortran_order': False"), "{header}");
        assert!(
            header.contains(&format!("'shape': ({},)", rows.len())),
            "{header}"
        );
        assert!(header.contains("('time', '<f8')"), "{header}");
        assert!(header.contains("('contact', '<i8')"), "{header}");
        assert!(header.contains("('contact_losses', '<u8')"), "{header}");
        assert_eq!(data.len(), rows.len() * cols.len() * 8);
        for (record, o) in data.chunks_exact(cols.len() * 8).zip(&rows) {
            for (field, c) in record.chunks_exact(8).zip(&cols) {
                let b: [u8; 8] = field.try_into().unwrap();
                let v = c.get(o);
                match c.kind {
                    ColumnKind::Float => assert_eq!(f64::from_le_bytes(b).to_bits(), v.to_bits()),
                    ColumnKind::Count => assert_eq!(u64::from_le_bytes(b), v as u64),
                    ColumnKind::Code => assert_eq!(i64::from_le_bytes(b), v as i64),
                }
            }
        }
    }

    #[test]
    fn formats_by_extension() {
        for (p, f) in [
            ("run.csv", TimeSeriesFormat::Csv),
            ("run.CSV", TimeSeriesFormat::Csv),
            ("/dev/stdout", TimeSeriesFormat::Csv),
            ("run.npy", TimeSeriesFormat::Npy),
        ] {
            assert_eq!(TimeSeriesFormat::for_path(Path::new(p)), Ok(f), "{p}");
        }
        let e = TimeSeriesFormat::for_path(Path::new("run.parquet")).unwrap_err();
        assert!(e.contains(".parquet") && e.contains(".npy"), "{e}");
    }
}
