//! The Parquet and MCAP log readers of `lda replay`: round trips bit for bit, the columns
//! and rows of the MCAP table view (zero-order hold on the clock topic), the errors named,
//! and reads of 10⁶ rows in bounded memory (a per-thread live-bytes allocator).
#![cfg(all(feature = "parquet", feature = "mcap"))]

use lda_test_support::mcap_log;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::fs::File;
use std::path::Path;
use std::sync::Arc;

use lda_runtime::replay::mcap::McapSource;
use lda_runtime::replay::parquet::{ParquetSource, ParquetWriter};
use lda_runtime::replay::source::{Source, SourceError};
use mcap_log::McapLog;
use parquet::data_type::{BoolType, DataType, DoubleType, FloatType, Int32Type, Int64Type};
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::parser::parse_message_type;

// ---------------------------------------------------------------------------------------
// Live bytes per thread (the test harness runs tests on threads of their own).

struct Live;

thread_local! {
    static LIVE: Cell<isize> = const { Cell::new(0) };
    static PEAK: Cell<isize> = const { Cell::new(0) };
}

fn track(delta: isize) {
    let _ = LIVE.try_with(|live| {
        let now = live.get() + delta;
        live.set(now);
        let _ = PEAK.try_with(|peak| peak.set(peak.get().max(now)));
    });
}

// SAFETY: forwards to the system allocator; tracking touches only const thread-locals.
unsafe impl GlobalAlloc for Live {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            track(layout.size() as isize);
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            track(layout.size() as isize);
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        track(-(layout.size() as isize));
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            track(new_size as isize - layout.size() as isize);
        }
        p
    }
}

#[global_allocator]
static ALLOCATOR: Live = Live;

fn live() -> isize {
    LIVE.with(Cell::get)
}

/// The peak of live bytes since the last call (which restarts it from the bytes live now).
fn peak_since_last() -> isize {
    let peak = PEAK.with(Cell::get);
    PEAK.with(|p| p.set(live()));
    peak
}

// ---------------------------------------------------------------------------------------
// Helpers.

fn names(columns: &[&str]) -> Vec<String> {
    columns.iter().map(|c| (*c).to_owned()).collect()
}

/// A deterministic xorshift sequence.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }

    /// Any finite f64, of any exponent (subnormals, −0 included) one time in four; else a
    /// value in [−100, 100).
    fn value(&mut self) -> f64 {
        let bits = self.next();
        if bits.is_multiple_of(4) {
            let x = f64::from_bits(self.next());
            if x.is_finite() {
                return x;
            }
        }
        (bits >> 11) as f64 * (1.0 / (1u64 << 53) as f64) * 200.0 - 100.0
    }
}

/// Every row of `source` (panics on an error).
fn rows(source: &mut dyn Source) -> Vec<(u64, Vec<f64>)> {
    let mut out = Vec::new();
    let mut row = vec![0.0; source.columns().len()];
    while source.next_row(&mut row).unwrap_or_else(|e| panic!("{e}")) {
        out.push((source.row(), row.clone()));
    }
    out
}

/// The rows before the first error, and the error.
fn rows_until_error(source: &mut dyn Source) -> (usize, SourceError) {
    let mut row = vec![0.0; source.columns().len()];
    let mut n = 0;
    loop {
        match source.next_row(&mut row) {
            Ok(true) => n += 1,
            Ok(false) => panic!("no error after {n} rows"),
            Err(e) => return (n, e),
        }
    }
}

fn assert_bits(got: &[f64], want: &[f64], context: &str) {
    let g: Vec<u64> = got.iter().map(|x| x.to_bits()).collect();
    let w: Vec<u64> = want.iter().map(|x| x.to_bits()).collect();
    assert_eq!(g, w, "{context}: {got:?} against {want:?}");
}

/// The documented conversion of MCAP nanoseconds to seconds.
fn seconds(ns: u64) -> f64 {
    (ns / 1_000_000_000) as f64 + (ns % 1_000_000_000) as f64 / 1e9
}

// ---------------------------------------------------------------------------------------
// Parquet.

#[test]
fn parquet_round_trip_is_bit_identical_in_any_column_order() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let path = dir.path().join("log.parquet");
    let columns = names(&["t", "a", "b"]);
    let mut rng = Rng(7);
    // Three row groups and a bit, with the special values.
    let specials = [
        0.0,
        -0.0,
        f64::MIN_POSITIVE / 4.0,
        f64::MAX,
        f64::NAN,
        f64::INFINITY,
    ];
    let table: Vec<[f64; 3]> = (0..140_000)
        .map(|i| {
            let b = specials.get(i).copied().unwrap_or_else(|| rng.value());
            [i as f64 * 1e-3, rng.value(), b]
        })
        .collect();
    let mut writer = ParquetWriter::create(&path, &columns).unwrap_or_else(|e| panic!("{e}"));
    for row in &table {
        writer.write_row(row).unwrap_or_else(|e| panic!("{e}"));
    }
    writer.finish().unwrap_or_else(|e| panic!("{e}"));

    let mut all = ParquetSource::open(&path, &columns).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(all.fraction(), Some(0.0));
    let got = rows(&mut all);
    assert_eq!(got.len(), table.len());
    for (i, (row, values)) in got.iter().enumerate() {
        assert_eq!(*row, i as u64 + 1);
        assert_bits(values, &table[i], &format!("row {row}"));
    }
    assert_eq!(all.fraction(), Some(1.0));

    let mut some =
        ParquetSource::open(&path, &names(&["b", "t"])).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(some.columns(), &names(&["b", "t"])[..]);
    for (i, (_, values)) in rows(&mut some).iter().enumerate() {
        assert_bits(
            values,
            &[table[i][2], table[i][0]],
            &format!("row {}", i + 1),
        );
    }
}

#[test]
fn parquet_writer_checks_the_row_length() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let path = dir.path().join("log.parquet");
    let mut writer =
        ParquetWriter::create(&path, &names(&["x", "y"])).unwrap_or_else(|e| panic!("{e}"));
    let e = writer.write_row(&[1.0]).err().map(|e| e.to_string());
    assert!(e.is_some_and(|e| e.contains("a row of 1 values for 2 columns")));
    writer.finish().unwrap_or_else(|e| panic!("{e}"));
    // An empty table reads as no rows.
    let mut source = ParquetSource::open(&path, &names(&["y"])).unwrap_or_else(|e| panic!("{e}"));
    assert!(rows(&mut source).is_empty());
}

#[test]
fn parquet_missing_column_lists_the_columns() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let path = dir.path().join("log.parquet");
    let mut writer =
        ParquetWriter::create(&path, &names(&["t", "a_g"])).unwrap_or_else(|e| panic!("{e}"));
    writer
        .write_row(&[0.0, 1.0])
        .unwrap_or_else(|e| panic!("{e}"));
    writer.finish().unwrap_or_else(|e| panic!("{e}"));
    match ParquetSource::open(&path, &names(&["t", "a_G"])) {
        Err(SourceError::MissingColumn {
            column, available, ..
        }) => {
            assert_eq!(column, "a_G");
            assert_eq!(available, "t, a_g");
        }
        Err(e) => panic!("{e}"),
        Ok(_) => panic!("no error"),
    }
}

/// Writes a Parquet file of the schema `schema` with the parquet crate: `write` fills the
/// columns (in schema order) of one row group.
fn write_raw(path: &Path, schema: &str, write: impl FnOnce(&mut Columns<'_, '_>)) {
    let schema = Arc::new(parse_message_type(schema).unwrap_or_else(|e| panic!("{e}")));
    let file = File::create(path).unwrap_or_else(|e| panic!("{e}"));
    let props = Arc::new(WriterProperties::builder().build());
    let mut writer =
        SerializedFileWriter::new(file, schema, props).unwrap_or_else(|e| panic!("{e}"));
    let mut group = writer.next_row_group().unwrap_or_else(|e| panic!("{e}"));
    write(&mut Columns(&mut group));
    group.close().unwrap_or_else(|e| panic!("{e}"));
    writer.close().unwrap_or_else(|e| panic!("{e}"));
}

struct Columns<'g, 'w>(&'g mut parquet::file::writer::SerializedRowGroupWriter<'w, File>);

impl Columns<'_, '_> {
    fn next<T: DataType>(&mut self, values: &[T::T], def: Option<&[i16]>, rep: Option<&[i16]>) {
        let mut column = self
            .0
            .next_column()
            .unwrap_or_else(|e| panic!("{e}"))
            .unwrap_or_else(|| panic!("fewer columns"));
        column
            .typed::<T>()
            .write_batch(values, def, rep)
            .unwrap_or_else(|e| panic!("{e}"));
        column.close().unwrap_or_else(|e| panic!("{e}"));
    }
}

#[test]
fn parquet_null_is_a_value_error_at_its_row() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let path = dir.path().join("nulls.parquet");
    write_raw(
        &path,
        "message s { required double t; optional double x; }",
        |c| {
            c.next::<DoubleType>(&[0.0, 0.1, 0.2, 0.3], None, None);
            // Rows 1, 2 and 4 have values; row 3 is null.
            c.next::<DoubleType>(&[1.5, 2.5, 4.5], Some(&[1, 1, 0, 1]), None);
        },
    );
    // The optional column reads where it has values.
    let mut source =
        ParquetSource::open(&path, &names(&["x", "t"])).unwrap_or_else(|e| panic!("{e}"));
    let mut row = [0.0; 2];
    for want in [[1.5, 0.0], [2.5, 0.1]] {
        assert!(matches!(source.next_row(&mut row), Ok(true)));
        assert_bits(&row, &want, "before the null");
    }
    match source.next_row(&mut row) {
        Err(SourceError::Value {
            row,
            column,
            message,
            ..
        }) => {
            assert_eq!(
                (row, column.as_str(), message.as_str()),
                (3, "x", "missing (null)")
            );
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn parquet_integer_time_boolean_and_nested_columns_convert() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let path = dir.path().join("types.parquet");
    let schema = "message s {
        required int64 ns (TIMESTAMP(NANOS,true));
        required int64 us (TIMESTAMP(MICROS,false));
        required int64 ms (TIMESTAMP_MILLIS);
        required int32 tod (TIME(MILLIS,false));
        required int64 n;
        required int32 u (INTEGER(32,false));
        required boolean flag;
        required float f;
        required group imu { required double z; }
    }";
    let ns = [1_700_000_000_123_456_789i64, -1_500_000_001];
    let us = [1_700_000_000_123_456i64, 7];
    let ms = [1_700_000_000_123i64, -1];
    let tod = [86_399_999i32, 0];
    let n = [-(1i64 << 53) - 1, 42];
    let u = [-1i32, 3];
    write_raw(&path, schema, |c| {
        c.next::<Int64Type>(&ns, None, None);
        c.next::<Int64Type>(&us, None, None);
        c.next::<Int64Type>(&ms, None, None);
        c.next::<Int32Type>(&tod, None, None);
        c.next::<Int64Type>(&n, None, None);
        c.next::<Int32Type>(&u, None, None);
        c.next::<BoolType>(&[true, false], None, None);
        c.next::<FloatType>(&[0.1f32, -3.5], None, None);
        c.next::<DoubleType>(&[9.81, -0.0], None, None);
    });
    let columns = names(&["ns", "us", "ms", "tod", "n", "u", "flag", "f", "imu.z"]);
    let mut source = ParquetSource::open(&path, &columns).unwrap_or_else(|e| panic!("{e}"));
    let got = rows(&mut source);
    let secs =
        |v: i64, units: i64| v.div_euclid(units) as f64 + v.rem_euclid(units) as f64 / units as f64;
    for (i, (_, row)) in got.iter().enumerate() {
        let want = [
            secs(ns[i], 1_000_000_000),
            secs(us[i], 1_000_000),
            secs(ms[i], 1_000),
            secs(i64::from(tod[i]), 1_000),
            n[i] as f64,
            f64::from(u[i] as u32),
            [1.0, 0.0][i],
            f64::from([0.1f32, -3.5][i]),
            [9.81, -0.0][i],
        ];
        assert_bits(row, &want, &format!("row {}", i + 1));
    }
    assert_eq!(got[0].1[0], 1_700_000_000.0 + 0.123_456_789);
    assert_eq!(got[1].1[0], -2.0 + 0.499_999_999);
    assert_eq!(got[0].1[2], 1_700_000_000.123);
}

#[test]
fn parquet_repeated_and_text_columns_are_refused() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let path = dir.path().join("lists.parquet");
    write_raw(
        &path,
        "message s { required double t; repeated double arr; required binary s (UTF8); }",
        |c| {
            c.next::<DoubleType>(&[0.0], None, None);
            c.next::<DoubleType>(&[1.0, 2.0], Some(&[1, 1]), Some(&[0, 1]));
            c.next::<parquet::data_type::ByteArrayType>(&["x".into()], None, None);
        },
    );
    for (column, words) in [("arr", "is repeated"), ("s", "BYTE_ARRAY")] {
        match ParquetSource::open(&path, &names(&["t", column])) {
            Err(SourceError::Format { message, .. }) => {
                assert!(message.contains(words), "{message}")
            }
            Err(e) => panic!("{e}"),
            Ok(_) => panic!("`{column}` read"),
        }
    }
}

#[test]
fn parquet_not_a_parquet_file() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let path = dir.path().join("log.parquet");
    std::fs::write(&path, "t,x\n0,1\n").unwrap_or_else(|e| panic!("{e}"));
    assert!(matches!(
        ParquetSource::open(&path, &names(&["t"])),
        Err(SourceError::Format { .. })
    ));
}

/// 10⁶ rows written and read back: the writer and the reader hold the same memory after the
/// first row groups as over the whole file, a small part of the file's size.
#[test]
fn parquet_million_rows_in_bounded_memory() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let path = dir.path().join("big.parquet");
    let columns = names(&["t", "x", "y"]);
    let value = |i: usize| [i as f64 * 1e-3, (i as f64).sin(), (i as f64 * 0.37).cos()];
    let rows_total = 1_000_000;

    let base = live();
    peak_since_last();
    let mut writer = ParquetWriter::create(&path, &columns).unwrap_or_else(|e| panic!("{e}"));
    for i in 0..rows_total {
        writer
            .write_row(&value(i))
            .unwrap_or_else(|e| panic!("{e}"));
        if i == 200_000 {
            let early = peak_since_last() - base;
            assert!(early < 16 << 20, "writer: {early} bytes");
        }
    }
    writer.finish().unwrap_or_else(|e| panic!("{e}"));
    let writing = peak_since_last() - base;
    assert!(writing < 16 << 20, "writer: {writing} bytes");
    let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    assert!(size > 8 << 20, "file of {size} bytes");

    let base = live();
    peak_since_last();
    let mut source = ParquetSource::open(&path, &columns).unwrap_or_else(|e| panic!("{e}"));
    let mut row = [0.0; 3];
    let mut n = 0;
    let mut early = 0;
    while source.next_row(&mut row).unwrap_or_else(|e| panic!("{e}")) {
        assert_bits(&row, &value(n), "row");
        n += 1;
        if n == 200_000 {
            early = peak_since_last() - base;
            assert!((0.15..0.25).contains(&source.fraction().unwrap_or(0.0)));
        }
    }
    let late = peak_since_last() - base;
    assert_eq!(n, rows_total);
    assert!(early < 8 << 20, "reader: {early} bytes");
    assert!(
        late <= early + (1 << 20),
        "reader grew: {early} then {late} bytes"
    );
}

// ---------------------------------------------------------------------------------------
// MCAP.

const MS: u64 = 1_000_000;

/// A log's messages in file order: `/servo` (JSON, a_g and u) every millisecond, and
/// `/joints` (CDR JointState) at 5, 15, 25… ms (the log time of a servo message, after it in
/// the file) and at 10.5, 20.5… ms (between two servo messages).
struct Recorded {
    servo: Vec<(u64, [f64; 2])>,
    joints: Vec<Joints>,
}

/// A JointState message: log time, stamp, positions, velocities (no efforts).
struct Joints(u64, (i32, u32), [f64; 3], [f64; 2]);

fn record(path: &Path, n_servo: u64) -> Recorded {
    let mut rng = Rng(11);
    let mut log = McapLog::create(path);
    log.publish_lag(250);
    let mut rec = Recorded {
        servo: Vec::new(),
        joints: Vec::new(),
    };
    let joint = |log: &mut McapLog, rec: &mut Recorded, rng: &mut Rng, t: u64| {
        let stamp = (
            i32::try_from(t / 1_000_000_000).unwrap_or(0),
            (t % 1_000_000_000) as u32 + 3,
        );
        let position = [rng.value(), rng.value(), rng.value()];
        let velocity = [rng.value(), f64::NAN];
        log.joint_state(
            "/joints",
            t,
            stamp,
            &["shoulder", "elbow", "wrist"],
            &position,
            &velocity,
            &[],
        );
        rec.joints.push(Joints(t, stamp, position, velocity));
    };
    for i in 1..=n_servo {
        let t = i * MS;
        let values = [rng.value(), rng.value()];
        log.json("/servo", t, &[("a_g", values[0]), ("u", values[1])]);
        rec.servo.push((t, values));
        let k = i / 5;
        if i % 5 == 0 && k % 2 == 1 {
            // 5, 15, 25… ms: at the servo message's log time, after it in the file.
            joint(&mut log, &mut rec, &mut rng, t);
        }
        if i % 10 == 0 {
            // 10.5, 20.5… ms: between servo messages.
            joint(&mut log, &mut rec, &mut rng, t + MS / 2);
        }
    }
    log.finish();
    rec
}

#[test]
fn mcap_rows_hold_the_latest_message_of_the_other_topics() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let path = dir.path().join("log.mcap");
    let rec = record(&path, 2000);
    let columns = names(&[
        "/servo.a_g",
        "/servo.log_time",
        "/joints.position.elbow",
        "/joints.velocity[1]",
        "/joints.header.stamp",
        "/servo.u",
        "/joints.log_time",
        "/joints.publish_time",
    ]);
    let mut source = McapSource::open(&path, &columns).unwrap_or_else(|e| panic!("{e}"));
    let got = rows(&mut source);
    // The model: the latest joint message at or before each servo message.
    let mut want = Vec::new();
    for (i, (t, servo)) in rec.servo.iter().enumerate() {
        let Some(j) = rec.joints.iter().rev().find(|j| j.0 <= *t) else {
            continue;
        };
        let stamp = f64::from(j.1 .0) + f64::from(j.1 .1) / 1e9;
        let row = vec![
            servo[0],
            seconds(*t),
            j.2[1],
            j.3[1],
            stamp,
            servo[1],
            seconds(j.0),
            seconds(j.0 - 250),
        ];
        want.push((i as u64 + 1, row));
    }
    // Rows 1–4 are skipped (no joint message yet); row 5 has the joint message logged at
    // 5 ms, written after the servo message of 5 ms.
    assert_eq!(want[0].0, 5);
    assert_eq!(got.len(), want.len());
    for ((row, values), (want_row, want_values)) in got.iter().zip(&want) {
        assert_eq!(row, want_row);
        assert_bits(values, want_values, &format!("row {row}"));
    }
    assert_eq!(source.fraction(), Some(1.0));
}

#[test]
fn mcap_clock_topic_is_the_first_columns_topic() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let path = dir.path().join("log.mcap");
    let rec = record(&path, 300);
    let columns = names(&["/joints.position[0]", "/servo.u", "/joints.effort.wrist"]);
    let mut source = McapSource::open(&path, &columns).unwrap_or_else(|e| panic!("{e}"));
    // The effort array is empty: a value error at the first joint message.
    let (n, e) = rows_until_error(&mut source);
    assert_eq!(n, 0);
    match e {
        SourceError::Value {
            row,
            column,
            message,
            ..
        } => {
            assert_eq!((row, column.as_str()), (1, "/joints.effort.wrist"));
            assert!(message.contains("`effort` has 0 values"), "{message}");
            assert!(message.contains("message 1 of `/joints`"), "{message}");
        }
        e => panic!("{e}"),
    }

    let columns = names(&["/joints.position[0]", "/servo.u", "/joints.log_time"]);
    let mut source = McapSource::open(&path, &columns).unwrap_or_else(|e| panic!("{e}"));
    let got = rows(&mut source);
    assert_eq!(got.len(), rec.joints.len());
    for (k, ((row, values), j)) in got.iter().zip(&rec.joints).enumerate() {
        // Servo messages at the joint's log time come before it in the file: held.
        let servo = rec.servo.iter().rev().find(|s| s.0 <= j.0).map(|s| s.1[1]);
        assert_eq!(*row, k as u64 + 1);
        assert_bits(
            values,
            &[j.2[0], servo.unwrap_or(f64::NAN), seconds(j.0)],
            "row",
        );
    }
}

#[test]
fn mcap_json_paths_stamps_joint_names_and_float64() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let path = dir.path().join("log.mcap");
    let mut log = McapLog::create(&path);
    for i in 0..3u64 {
        let t = (i + 1) * MS;
        let imu = format!(
            r#"{{"header": {{"stamp": {{"sec": 12, "nanosec": {}}}, "frame_id": "imu"}},
               "linear_acceleration": {{"x": 0.1, "y": -0.2, "z": 9.80665}},
               "values": [1.5, 2.5, {}], "ok": {}, "label": "a\"b"}}"#,
            500_000_000 + i,
            i as f64 + 0.25,
            i % 2 == 0
        );
        log.json_text("/imu", t, &imu);
        log.json_text(
            "/js",
            t,
            r#"{"name": ["a", "b.c"], "position": [1.0, 2.0], "velocity": [3.0, 4.0e-300],
                "timestamp": {"sec": 1, "nsec": 5}}"#,
        );
        log.float64("/f", t, -(i as f64) - 0.5);
    }
    log.finish();
    let columns = names(&[
        "/imu.linear_acceleration.z",
        "/imu.values[2]",
        "/imu.header.stamp",
        "/imu.header.stamp.nanosec",
        "/imu.ok",
        "/js.position.b.c",
        "/js.velocity.b.c",
        "/js.velocity[0]",
        "/js.timestamp",
        "/f.data",
    ]);
    let mut source = McapSource::open(&path, &columns).unwrap_or_else(|e| panic!("{e}"));
    let got = rows(&mut source);
    assert_eq!(got.len(), 3);
    for (i, (row, values)) in got.iter().enumerate() {
        let ns = 500_000_000.0 + i as f64;
        // `/f` is logged at the same time as `/imu`, after it: held in the same row.
        let want = [
            9.80665,
            i as f64 + 0.25,
            12.0 + ns / 1e9,
            ns,
            [1.0, 0.0][i % 2],
            2.0,
            4.0e-300,
            3.0,
            1.0 + 5.0 / 1e9,
            -(i as f64) - 0.5,
        ];
        assert_eq!(*row, i as u64 + 1);
        assert_bits(values, &want, &format!("row {row}"));
    }

    for (column, words) in [
        ("/js.position.z", "no joint `z` in `name`: a, b.c"),
        ("/imu.label", "`a\"b` is not a number"),
        (
            "/imu.linear_acceleration",
            "missing (no such numeric field)",
        ),
        ("/imu.values[3]", "missing"),
    ] {
        let mut source =
            McapSource::open(&path, &names(&["/imu.ok", column])).unwrap_or_else(|e| panic!("{e}"));
        match rows_until_error(&mut source) {
            (
                0,
                SourceError::Value {
                    row: 1,
                    column: c,
                    message,
                    ..
                },
            ) => {
                assert_eq!(c, column);
                assert!(message.contains(words), "{message}");
            }
            (n, e) => panic!("{column}: {n} rows, {e}"),
        }
    }
}

#[test]
fn mcap_missing_field_names_the_message_and_column() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let path = dir.path().join("log.mcap");
    let mut log = McapLog::create(&path);
    for i in 1..=5u64 {
        if i == 3 {
            log.json("/servo", i * MS, &[("a_g", 1.0)]);
        } else {
            log.json("/servo", i * MS, &[("a_g", 1.0), ("u", i as f64)]);
        }
        // /imu's second message (between servo messages 4 and 5) has no z; its first a null x.
        if i == 2 {
            log.json_text("/imu", i * MS + 1, r#"{"z": 1.0, "x": null}"#);
        }
        if i == 4 {
            log.json_text("/imu", i * MS + 1, r#"{"x": 2.0}"#);
        }
    }
    log.finish();

    let mut source =
        McapSource::open(&path, &names(&["/servo.u"])).unwrap_or_else(|e| panic!("{e}"));
    match rows_until_error(&mut source) {
        (
            2,
            SourceError::Value {
                row,
                column,
                message,
                ..
            },
        ) => {
            assert_eq!((row, column.as_str()), (3, "/servo.u"));
            assert!(message.starts_with("missing"), "{message}");
            assert!(
                message.contains("message 3 of `/servo` (log_time 0.003 s)"),
                "{message}"
            );
        }
        (n, e) => panic!("{n} rows, {e}"),
    }

    // A non-clock topic: the error is at the clock row its message would first be held in.
    let mut source = McapSource::open(&path, &names(&["/servo.a_g", "/imu.z"]))
        .unwrap_or_else(|e| panic!("{e}"));
    match rows_until_error(&mut source) {
        (
            2,
            SourceError::Value {
                row,
                column,
                message,
                ..
            },
        ) => {
            assert_eq!((row, column.as_str()), (5, "/imu.z"));
            assert!(message.contains("message 2 of `/imu`"), "{message}");
        }
        (n, e) => panic!("{n} rows, {e}"),
    }
    let mut source = McapSource::open(&path, &names(&["/servo.a_g", "/imu.x"]))
        .unwrap_or_else(|e| panic!("{e}"));
    match rows_until_error(&mut source) {
        (
            0,
            SourceError::Value {
                row: 3, message, ..
            },
        ) => assert!(message.starts_with("missing (null)")),
        (n, e) => panic!("{n} rows, {e}"),
    }
}

#[test]
fn mcap_missing_topics_and_fields() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let path = dir.path().join("log.mcap");
    record(&path, 20);
    let missing = |columns: &[&str]| match McapSource::open(&path, &names(columns)) {
        Err(SourceError::MissingColumn {
            column, available, ..
        }) => (column, available),
        Err(e) => panic!("{e}"),
        Ok(_) => panic!("{columns:?} opened"),
    };
    let (column, available) = missing(&["/servo.a_g", "/imu.z"]);
    assert_eq!(column, "/imu.z");
    assert_eq!(
        available,
        "/joints.* (cdr sensor_msgs/msg/JointState), /servo.* (json Object)"
    );
    let (column, available) = missing(&["/joints.bogus"]);
    assert_eq!(column, "/joints.bogus");
    assert!(
        available.contains("/joints.position.<joint>"),
        "{available}"
    );

    // Without a summary: the topic is found missing at the end of the file.
    let bare = dir.path().join("bare.mcap");
    let options = mcap::WriteOptions::new()
        .emit_summary_records(false)
        .emit_summary_offsets(false);
    let mut log = McapLog::create_with(&bare, options);
    log.json("/servo", MS, &[("a_g", 1.0)]);
    log.finish();
    let mut source = McapSource::open(&bare, &names(&["/servo.a_g", "/imu.z"]))
        .unwrap_or_else(|e| panic!("{e}"));
    match rows_until_error(&mut source) {
        (
            0,
            SourceError::MissingColumn {
                column, available, ..
            },
        ) => {
            assert_eq!(
                (column.as_str(), available.as_str()),
                ("/imu.z", "/servo.* (json Object)")
            );
        }
        (n, e) => panic!("{n} rows, {e}"),
    }
    let mut source =
        McapSource::open(&bare, &names(&["/servo.a_g"])).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(rows(&mut source), vec![(1, vec![1.0])]);
}

#[test]
fn mcap_malformed_messages_and_files() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let path = dir.path().join("log.mcap");
    let mut log = McapLog::create(&path);
    log.json_text("/servo", MS, r#"{"a_g": 1.0"#);
    log.cdr(
        "/joints",
        "sensor_msgs/msg/JointState",
        "",
        MS,
        &[0, 1, 0, 0, 1, 0],
    );
    log.cdr("/odd", "geometry_msgs/msg/Twist", "", MS, &[0, 1, 0, 0]);
    log.finish();
    let format = |columns: &[&str]| {
        let mut source = match McapSource::open(&path, &names(columns)) {
            Ok(source) => source,
            Err(SourceError::Format { message, .. }) => return message,
            Err(e) => panic!("{e}"),
        };
        match rows_until_error(&mut source) {
            (0, SourceError::Format { message, .. }) => message,
            (n, e) => panic!("{n} rows, {e}"),
        }
    };
    let m = format(&["/servo.a_g"]);
    assert!(
        m.starts_with("message 1 of `/servo` (log_time 0.001 s): malformed JSON"),
        "{m}"
    );
    let m = format(&["/joints.position[0]"]);
    assert!(m.contains("CDR message truncated"), "{m}");
    let m = format(&["/odd.linear.x"]);
    assert!(
        m.contains("geometry_msgs/msg/Twist") && m.contains("`/odd.log_time`"),
        "{m}"
    );
    // The time columns of an undecoded topic are read.
    let mut source =
        McapSource::open(&path, &names(&["/odd.log_time"])).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(rows(&mut source), vec![(1, vec![0.001])]);
    assert_eq!(seconds(MS), 0.001);

    let not = dir.path().join("not.mcap");
    std::fs::write(&not, "t,x\n").unwrap_or_else(|e| panic!("{e}"));
    assert!(matches!(
        McapSource::open(&not, &names(&["/servo.a_g"])),
        Err(SourceError::Format { .. })
    ));
}

#[test]
fn mcap_cut_short_gives_its_rows_then_an_error() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let path = dir.path().join("log.mcap");
    let options = mcap::WriteOptions::new().use_chunks(false);
    let mut log = McapLog::create_with(&path, options);
    for i in 1..=100u64 {
        log.json("/servo", i * MS, &[("a_g", i as f64)]);
    }
    log.finish();
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{e}"));
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap_or_else(|e| panic!("{e}"));
    let mut source =
        McapSource::open(&cut, &names(&["/servo.a_g"])).unwrap_or_else(|e| panic!("{e}"));
    match rows_until_error(&mut source) {
        (n, SourceError::Format { message, .. }) => {
            assert!((10..60).contains(&n), "{n} rows");
            assert!(
                message.contains("ends in the middle of a record"),
                "{message}"
            );
        }
        (n, e) => panic!("{n} rows, {e}"),
    }
}

/// 10⁶ clock messages (and 10⁵ JointState messages) read in the memory of a few chunks.
#[test]
fn mcap_million_rows_in_bounded_memory() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let path = dir.path().join("big.mcap");
    let total = 1_000_000u64;
    let mut log = McapLog::create(&path);
    for i in 1..=total {
        let t = i * MS;
        log.json("/servo", t, &[("a_g", i as f64 * 0.5), ("u", -(i as f64))]);
        if i % 10 == 0 {
            log.joint_state("/joints", t, (0, 0), &["j"], &[i as f64], &[], &[]);
        }
    }
    log.finish();
    let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);

    let base = live();
    peak_since_last();
    let columns = names(&["/servo.a_g", "/servo.u", "/joints.position.j"]);
    let mut source = McapSource::open(&path, &columns).unwrap_or_else(|e| panic!("{e}"));
    let mut row = [0.0; 3];
    let (mut n, mut early) = (0u64, 0);
    while source.next_row(&mut row).unwrap_or_else(|e| panic!("{e}")) {
        n += 1;
        let i = source.row();
        let held = (i / 10 * 10) as f64;
        assert_bits(&row, &[i as f64 * 0.5, -(i as f64), held], "row");
        if n == 200_000 {
            early = peak_since_last() - base;
            assert!((0.1..0.3).contains(&source.fraction().unwrap_or(0.0)));
        }
    }
    let late = peak_since_last() - base;
    // The first 9 clock messages come before any joint message.
    assert_eq!(n, total - 9);
    assert!(
        early < 8 << 20,
        "reader: {early} bytes for a file of {size}"
    );
    assert!(
        late <= early + (1 << 20),
        "reader grew: {early} then {late} bytes"
    );
}

// ---------------------------------------------------------------------------------------
// Hostile logs (issue 28): corrupt files are input errors, never panics; logs are regular
// files; lengths are checked before they are allocated; CRCs are checked.

/// Opens `path` for `columns` (by its extension, as `lda replay` does) and reads every row:
/// the number of rows, or the first error.
fn read_all(path: &Path, columns: &[&str]) -> Result<usize, SourceError> {
    let mut source = lda_runtime::replay::open(path, &names(columns))?;
    let mut row = vec![0.0; columns.len()];
    let mut n = 0;
    while source.next_row(&mut row)? {
        n += 1;
    }
    Ok(n)
}

/// The file an error names.
fn named(e: &SourceError) -> &Path {
    match e {
        SourceError::Io { path, .. }
        | SourceError::Format { path, .. }
        | SourceError::MissingColumn { path, .. }
        | SourceError::Value { path, .. }
        | SourceError::NotRegular { path, .. }
        | SourceError::NoSamples { path }
        | SourceError::Unsupported { path, .. } => path,
    }
}

fn write_bytes(path: &Path, bytes: &[u8]) {
    std::fs::write(path, bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
}

fn small_parquet(path: &Path) -> Vec<u8> {
    let mut w = ParquetWriter::create(path, &names(&["t", "x"])).unwrap_or_else(|e| panic!("{e}"));
    for k in 0..5 {
        w.write_row(&[f64::from(k) * 0.001, f64::from(k)])
            .unwrap_or_else(|e| panic!("{e}"));
    }
    w.finish().unwrap_or_else(|e| panic!("{e}"));
    std::fs::read(path).unwrap_or_else(|e| panic!("{e}"))
}

/// Every byte of the footer changed (three ways), every truncation and random files: each is
/// read to its end or refused with an error naming the file; none panics (a panic would fail
/// this test). Truncations all lose the end magic and must be refused.
#[test]
fn corrupt_parquet_files_are_errors_never_panics() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let good = dir.path().join("good.parquet");
    let bytes = small_parquet(&good);
    assert_eq!(read_all(&good, &["t", "x"]).ok(), Some(5));
    let path = dir.path().join("bad.parquet");
    let n = bytes.len();
    let meta = u32::from_le_bytes(bytes[n - 8..n - 4].try_into().unwrap_or([0; 4])) as usize;
    let footer = n - 8 - meta;
    let (mut refused, mut caught) = (0, 0);
    let mut check = |bytes: &[u8], must_fail: bool, what: &str| {
        write_bytes(&path, bytes);
        match read_all(&path, &["t", "x"]) {
            Ok(rows) => assert!(!must_fail, "{what}: {rows} rows read"),
            Err(e) => {
                assert_eq!(named(&e), path.as_path(), "{what}: {e}");
                refused += 1;
                if e.to_string().contains("not a valid Parquet file") {
                    caught += 1;
                }
            }
        }
    };
    for at in footer..n {
        for change in [0xffu8, 0x01, 0x80] {
            let mut bad = bytes.clone();
            bad[at] ^= change;
            check(&bad, false, &format!("byte {at} ^ {change:#x}"));
        }
    }
    for len in 0..n {
        check(&bytes[..len], true, &format!("cut at {len}"));
    }
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    for i in 0..300 {
        let mut bad = bytes.clone();
        // Random bytes over the footer, or anywhere.
        let from = if i % 2 == 0 { footer } else { 4 };
        for _ in 0..1 + rng.next() % 8 {
            let at = from + (rng.next() as usize) % (n - 4 - from);
            bad[at] = rng.next() as u8;
        }
        check(&bad, false, &format!("random {i}"));
    }
    // Every cut and the end magic's bytes at least are refused.
    assert!(refused >= n + 12, "{refused} refused");
    eprintln!("{refused} corrupt Parquet files refused, {caught} of them from a caught panic");
}

#[test]
fn parquet_duplicate_date_and_unknown_columns_are_refused() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let path = dir.path().join("types.parquet");
    let schema = "message s {
        required double t;
        required double t;
        required int32 day (DATE);
        required int64 ms (TIMESTAMP(MILLIS,true));
    }";
    write_raw(&path, schema, |c| {
        c.next::<DoubleType>(&[0.5], None, None);
        c.next::<DoubleType>(&[7.0], None, None);
        c.next::<Int32Type>(&[19_000], None, None);
        c.next::<Int64Type>(&[1_500], None, None);
    });
    let refused = |column: &str| match ParquetSource::open(&path, &names(&[column])) {
        Err(SourceError::Format { message, .. }) => message,
        Err(e) => panic!("{column}: {e}"),
        Ok(_) => panic!("`{column}` read"),
    };
    let m = refused("t");
    assert!(m.contains("column `t` twice"), "{m}");
    let m = refused("day");
    assert!(m.contains("`day`") && m.contains("DATE"), "{m}");
    // A TIMESTAMP in milliseconds is read in seconds.
    let mut source = ParquetSource::open(&path, &names(&["ms"])).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(rows(&mut source), vec![(1, vec![1.5])]);
}

#[test]
fn logs_without_rows_are_refused_as_no_samples() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let csv = dir.path().join("header.csv");
    write_bytes(&csv, b"t,x\n");
    let parquet = dir.path().join("empty.parquet");
    ParquetWriter::create(&parquet, &names(&["t", "x"]))
        .and_then(ParquetWriter::finish)
        .unwrap_or_else(|e| panic!("{e}"));
    for path in [&csv, &parquet] {
        match read_all(path, &["t", "x"]) {
            Err(e @ SourceError::NoSamples { .. }) => {
                assert_eq!(named(&e), path.as_path());
                assert!(e.to_string().contains("no samples"), "{e}");
            }
            other => panic!("{}: {other:?}", path.display()),
        }
    }
}

#[test]
fn csv_fields_not_utf8_and_repeated_columns() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let path = dir.path().join("latin1.csv");
    write_bytes(&path, b"t,x\n0,1\n0.5,caf\xe9\n");
    match read_all(&path, &["t", "x"]) {
        Err(SourceError::Value {
            row,
            column,
            message,
            ..
        }) => {
            assert_eq!((row, column.as_str()), (2, "x"));
            assert!(message.contains("not UTF-8"), "{message}");
        }
        other => panic!("{other:?}"),
    }
    let twice = dir.path().join("twice.csv");
    write_bytes(&twice, b"t,x, x\n0,1,2\n");
    match read_all(&twice, &["t", "x"]) {
        Err(SourceError::Format { message, .. }) => {
            assert!(message.contains("`x` twice"), "{message}")
        }
        other => panic!("{other:?}"),
    }
}

/// Directories, FIFOs and links to devices are refused before they are opened, in every
/// format (the read runs on a thread: a FIFO that blocked would fail the test, not hang it);
/// empty files are refused as malformed.
#[cfg(unix)]
#[test]
fn logs_that_are_not_regular_files_are_refused_before_opening() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    for ext in ["csv", "parquet", "mcap"] {
        let folder = dir.path().join(format!("folder.{ext}"));
        std::fs::create_dir(&folder).unwrap_or_else(|e| panic!("{e}"));
        let zero = dir.path().join(format!("zero.{ext}"));
        std::os::unix::fs::symlink("/dev/zero", &zero).unwrap_or_else(|e| panic!("{e}"));
        let fifo = dir.path().join(format!("fifo.{ext}"));
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        let mut cases = vec![(folder, "a directory"), (zero, "a character device")];
        if made.is_ok_and(|s| s.success()) {
            cases.push((fifo, "a FIFO (named pipe)"));
        }
        for (path, what) in cases {
            let (tx, rx) = std::sync::mpsc::channel();
            let p = path.clone();
            std::thread::spawn(move || tx.send(read_all(&p, &["t"]).map_err(|e| e.to_string())));
            let got = rx.recv_timeout(std::time::Duration::from_secs(20));
            let Ok(got) = got else {
                let _ = std::fs::OpenOptions::new().write(true).open(&path);
                panic!("{}: reading blocked", path.display());
            };
            let want = format!(
                "{}: cannot read {what}: a log must be a regular file",
                path.display()
            );
            assert_eq!(got, Err(want));
        }
        let empty = dir.path().join(format!("empty.{ext}"));
        write_bytes(&empty, b"");
        let e = read_all(&empty, &["t"]).err();
        assert_eq!(e.as_ref().map(named), Some(empty.as_path()), "{e:?}");
    }
}

/// A small MCAP file of `/servo` JSON messages `{"a_g": k.5}` (k = 1…n), with `options`.
fn servo_mcap(path: &Path, n: u64, options: mcap::WriteOptions) -> Vec<u8> {
    let mut log = McapLog::create_with(path, options);
    for k in 1..=n {
        log.json("/servo", k * MS, &[("a_g", k as f64 + 0.5)]);
    }
    log.finish();
    std::fs::read(path).unwrap_or_else(|e| panic!("{e}"))
}

fn lz4() -> mcap::WriteOptions {
    mcap::WriteOptions::new().compression(Some(mcap::Compression::Lz4))
}

fn set_u64(bytes: &mut [u8], at: usize, v: u64) {
    bytes[at..at + 8].copy_from_slice(&v.to_le_bytes());
}

/// Opens and reads `path` for `/servo.a_g`: the rows before the error, the error, and the
/// peak of bytes live meanwhile (beyond those live before).
fn mcap_error_and_peak(path: &Path) -> (usize, SourceError, isize) {
    let _ = peak_since_last();
    let before = live();
    let result = McapSource::open(path, &names(&["/servo.a_g"]))
        .map(|mut source| rows_until_error(&mut source));
    let peak = peak_since_last() - before;
    match result {
        Ok((n, e)) => (n, e, peak),
        Err(e) => (0, e, peak),
    }
}

/// A record claiming 2³⁰ bytes, at the top level, inside an uncompressed chunk, and a chunk
/// claiming 2³⁰ bytes uncompressed: each is refused before anything near its size is
/// allocated (the files are a few kB; the peak is measured by the counting allocator).
#[test]
fn mcap_huge_lengths_are_refused_before_allocating() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let huge = 1u64 << 30;
    let path = dir.path().join("huge.mcap");
    let bound = 1 << 20;
    // A message record at the top level.
    let mut bytes = servo_mcap(&path, 20, mcap::WriteOptions::new().use_chunks(false));
    let records = mcap_log::records(&bytes);
    let message = records
        .iter()
        .find(|r| r.opcode == 0x05)
        .unwrap_or_else(|| panic!("no message"));
    set_u64(&mut bytes, message.offset + 1, huge);
    write_bytes(&path, &bytes);
    let (_, e, peak) = mcap_error_and_peak(&path);
    assert!(peak < bound, "{peak} bytes allocated: {e}");
    let m = e.to_string();
    let left = bytes.len() - message.offset - 9;
    let want = format!("the record claims {huge} bytes, {left} are left");
    assert!(
        m.contains(&want) && m.contains(&format!("byte {}", message.offset)),
        "{m}"
    );
    // The first record inside an uncompressed chunk.
    let mut bytes = servo_mcap(&path, 20, mcap::WriteOptions::new().compression(None));
    let chunk = mcap_log::records(&bytes)
        .into_iter()
        .find(|r| r.opcode == 0x06)
        .unwrap_or_else(|| panic!("no chunk"));
    let (first, records_len) = chunk.chunk_records.unwrap_or_else(|| panic!("no records"));
    set_u64(&mut bytes, first + 1, huge);
    write_bytes(&path, &bytes);
    let (rows, e, peak) = mcap_error_and_peak(&path);
    assert!(peak < bound, "{peak} bytes allocated: {e}");
    let want = format!(
        "the chunk at byte {} is corrupt: the record at byte {first} (opcode {:#04x}) claims \
         {huge} bytes, {} are left in the chunk",
        chunk.offset,
        bytes[first],
        records_len - 9
    );
    assert_eq!(
        (rows, e.to_string()),
        (0, format!("{}: {want}", path.display()))
    );
    // A compressed chunk's uncompressed size.
    let mut bytes = servo_mcap(&path, 20, lz4());
    let chunk = mcap_log::records(&bytes)
        .into_iter()
        .find(|r| r.opcode == 0x06)
        .unwrap_or_else(|| panic!("no chunk"));
    set_u64(&mut bytes, chunk.offset + 9 + 16, huge);
    write_bytes(&path, &bytes);
    let (_, e, peak) = mcap_error_and_peak(&path);
    assert!(peak < bound, "{peak} bytes allocated: {e}");
    let m = e.to_string();
    assert!(
        m.contains(&format!("the chunk at byte {} is corrupt", chunk.offset))
            && m.contains(&format!("claims {huge} bytes uncompressed")),
        "{m}"
    );
}

/// One byte of a message changed (`1.5` → `3.5`) in an uncompressed chunk: the chunk's CRC
/// no longer matches, and no row of it is given; without chunks, the data section's CRC.
#[test]
fn mcap_crc_mismatches_are_refused() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let path = dir.path().join("crc.mcap");
    let mut bytes = servo_mcap(&path, 5, mcap::WriteOptions::new().compression(None));
    let chunk = mcap_log::records(&bytes)
        .into_iter()
        .find(|r| r.opcode == 0x06)
        .unwrap_or_else(|| panic!("no chunk"));
    let (first, len) = chunk.chunk_records.unwrap_or_else(|| panic!("no records"));
    let at = first
        + bytes[first..first + len]
            .windows(3)
            .position(|w| w == b"1.5")
            .unwrap_or_else(|| panic!("no 1.5"));
    bytes[at] = b'3';
    write_bytes(&path, &bytes);
    let (rows, e, _) = mcap_error_and_peak(&path);
    let m = e.to_string();
    assert_eq!(rows, 0, "{m}");
    assert!(
        m.contains(&format!("the chunk at byte {} is corrupt", chunk.offset)),
        "{m}"
    );
    let mut bytes = servo_mcap(&path, 5, mcap::WriteOptions::new().use_chunks(false));
    let at = bytes
        .windows(3)
        .position(|w| w == b"1.5")
        .unwrap_or_else(|| panic!("no 1.5"));
    bytes[at] = b'3';
    write_bytes(&path, &bytes);
    let (rows, e, _) = mcap_error_and_peak(&path);
    let m = e.to_string();
    assert!(
        rows <= 5 && m.contains("the data section is corrupt"),
        "{m}"
    );
}

/// Every truncation and random changes of lz4-compressed and uncompressed files: read to
/// the end or refused naming the file, never a panic.
#[test]
fn corrupt_mcap_files_are_errors_never_panics() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let path = dir.path().join("bad.mcap");
    let mut rng = Rng(0x2545_f491_4f6c_dd1d);
    for options in [
        lz4(),
        mcap::WriteOptions::new().compression(None),
        mcap::WriteOptions::new().use_chunks(false),
    ] {
        let bytes = servo_mcap(&path, 8, options);
        let n = bytes.len();
        let check = |bad: &[u8], what: &str| {
            write_bytes(&path, bad);
            if let Err(e) = read_all(&path, &["/servo.a_g"]) {
                assert_eq!(named(&e), path.as_path(), "{what}: {e}");
            }
        };
        for len in 0..n {
            check(&bytes[..len], &format!("cut at {len}"));
        }
        for i in 0..300 {
            let mut bad = bytes.clone();
            for _ in 0..1 + rng.next() % 4 {
                let at = 8 + (rng.next() as usize) % (n - 16);
                bad[at] = rng.next() as u8;
            }
            check(&bad, &format!("random {i}"));
        }
    }
}

#[test]
fn mcap_json_repeated_keys_are_refused() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let path = dir.path().join("keys.mcap");
    let mut log = McapLog::create(&path);
    log.json_text("/servo", MS, r#"{"a_g": 1.0, "h": {"s": 1}}"#);
    log.json_text("/servo", 2 * MS, r#"{"a_g": 1.0, "h": {"s": 1, "s": 2}}"#);
    log.json_text("/servo", 3 * MS, r#"{"a_g": 1.0, "a_g": 2.0}"#);
    log.finish();
    let error = |column: &str| {
        let mut source =
            McapSource::open(&path, &names(&[column])).unwrap_or_else(|e| panic!("{e}"));
        rows_until_error(&mut source)
    };
    let (rows, e) = error("/servo.h.s");
    let m = e.to_string();
    assert_eq!(rows, 1, "{m}");
    assert!(
        m.contains("message 2 of `/servo` (log_time 0.002 s)")
            && m.contains("the key `h.s` appears twice"),
        "{m}"
    );
    let (rows, e) = error("/servo.a_g");
    let m = e.to_string();
    assert_eq!(rows, 2, "{m}");
    assert!(
        m.contains("message 3 of `/servo` (log_time 0.003 s)")
            && m.contains("the key `a_g` appears twice"),
        "{m}"
    );
}

/// A log cut to a tenth of its length after it was opened (a recorder rewriting it): the
/// rows read then end in an error naming the file, or in fewer rows; never a panic.
#[test]
fn a_log_that_shrinks_while_read_is_an_error_or_fewer_rows() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let csv = dir.path().join("servo.csv");
    lda_test_support::logs::write_csv(&csv, 20_000).unwrap_or_else(|e| panic!("{e}"));
    let parquet = dir.path().join("servo.parquet");
    lda_test_support::logs::write_parquet(&parquet, 200_000).unwrap_or_else(|e| panic!("{e}"));
    let mcap = dir.path().join("servo.mcap");
    servo_mcap(&mcap, 20_000, lz4());
    for (path, column, total) in [
        (&csv, "a_g", 20_000),
        (&parquet, "a_g", 200_000),
        (&mcap, "/servo.a_g", 20_000),
    ] {
        let mut source =
            lda_runtime::replay::open(path, &names(&[column])).unwrap_or_else(|e| panic!("{e}"));
        let len = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
        let file = std::fs::OpenOptions::new().write(true).open(path);
        file.and_then(|f| f.set_len(len / 10))
            .unwrap_or_else(|e| panic!("{e}"));
        let mut row = [0.0];
        let mut n = 0;
        let end = loop {
            match source.next_row(&mut row) {
                Ok(true) => n += 1,
                Ok(false) => break None,
                Err(e) => break Some(e),
            }
        };
        match end {
            Some(e) => assert_eq!(named(&e), path.as_path(), "{e}"),
            None => assert!(n < total, "{}: all {n} rows", path.display()),
        }
    }
}
