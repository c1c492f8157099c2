//! Columns `<topic>.<field>`: split into their topic and field, grouped by topic (the clock
//! topic first), and the seconds of the time columns.

use std::path::Path;

use crate::replay::source::SourceError;

/// Each column's (topic, field): indices in `McapSource::topics` and `Topic::fields`.
pub(super) type Slots = Vec<(usize, usize)>;

/// A wanted topic: the fields asked of it, and their latest values.
pub(super) struct Topic {
    pub name: String,
    pub fields: Vec<String>,
    pub values: Vec<f64>,
    /// The messages of the topic read so far.
    pub messages: u64,
}

/// The wanted topics (the clock topic first) and each column's (topic, field).
pub(super) fn plan_topics(
    path: &Path,
    wanted: &[String],
    known: Option<&[&str]>,
) -> Result<(Vec<Topic>, Slots), SourceError> {
    let mut topics: Vec<Topic> = Vec::new();
    let mut slots = Vec::with_capacity(wanted.len());
    for column in wanted {
        let (name, field) = split_column(column, known).ok_or_else(|| SourceError::Format {
            path: path.to_path_buf(),
            message: format!("column `{column}` is not `<topic>.<field>`"),
        })?;
        let t = match topics.iter().position(|t| t.name == name) {
            Some(t) => t,
            None => {
                topics.push(Topic {
                    name: name.to_owned(),
                    fields: Vec::new(),
                    values: Vec::new(),
                    messages: 0,
                });
                topics.len() - 1
            }
        };
        topics[t].fields.push(field.to_owned());
        topics[t].values.push(f64::NAN);
        slots.push((t, topics[t].fields.len() - 1));
    }
    Ok((topics, slots))
}

/// `<topic>.<field>`: by the longest known topic, else at the first `.` after the first
/// character.
fn split_column<'a>(column: &'a str, known: Option<&[&str]>) -> Option<(&'a str, &'a str)> {
    let by_topic = known.into_iter().flatten().filter_map(|topic| {
        let field = column.strip_prefix(topic)?.strip_prefix('.')?;
        (!field.is_empty()).then(|| (&column[..topic.len()], field))
    });
    if let Some(best) = by_topic.max_by_key(|(topic, _)| topic.len()) {
        return Some(best);
    }
    let dot = column.get(1..)?.find('.')? + 1;
    let (topic, field) = (&column[..dot], &column[dot + 1..]);
    (!field.is_empty()).then_some((topic, field))
}

/// Seconds from nanoseconds, split so that the whole seconds stay exact.
pub(super) fn seconds(ns: u64) -> f64 {
    (ns / 1_000_000_000) as f64 + (ns % 1_000_000_000) as f64 / 1e9
}

/// Seconds from nanoseconds as exact decimal text, for messages (`0.003`, `12.5`).
pub(super) fn seconds_text(ns: u64) -> String {
    let fraction = format!("{:09}", ns % 1_000_000_000);
    let fraction = fraction.trim_end_matches('0');
    let fraction = if fraction.is_empty() { "0" } else { fraction };
    format!("{}.{fraction}", ns / 1_000_000_000)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_split() {
        assert_eq!(split_column("/servo.a_g", None), Some(("/servo", "a_g")));
        assert_eq!(
            split_column("/js.position.arm.j1", None),
            Some(("/js", "position.arm.j1"))
        );
        assert_eq!(
            split_column("/a.b.c", Some(&["/a", "/a.b"])),
            Some(("/a.b", "c"))
        );
        assert_eq!(split_column("/servo", None), None);
        assert_eq!(split_column("/servo.", None), None);
    }

    #[test]
    fn seconds_split() {
        assert_eq!(seconds(1_500_000_000), 1.5);
        assert_eq!(seconds(0), 0.0);
        assert_eq!(seconds(u64::MAX), 18_446_744_073.0 + 709_551_615.0 / 1e9);
        assert_eq!(seconds(3_000_000), 0.003);
        assert_eq!(seconds_text(3_000_000), "0.003");
        assert_eq!(seconds_text(12_000_000_000), "12.0");
        assert_eq!(seconds_text(1_000_000_001), "1.000000001");
    }
}
