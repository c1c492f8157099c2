//! How a channel's messages serve its topic's fields ([`Route`], resolved once per channel
//! from its encoding and schema), and a message decoded into its topic's values.

use mcap::Message;

use super::cdr::{self, JointState};
use super::columns::{seconds, Topic};
use super::joints::{joint_field, joint_value, JointField};
use super::json::{Captured, JsonField, JsonPlan};
use super::summary::ChannelInfo;
use crate::replay::source::listed;

/// The schema names of the decoded CDR messages.
const JOINT_STATE: [&str; 2] = ["sensor_msgs/msg/JointState", "sensor_msgs/JointState"];
const FLOAT64: [&str; 2] = ["std_msgs/msg/Float64", "std_msgs/Float64"];

/// How a channel's messages are decoded.
pub(super) struct Route {
    /// Its topic's index among the wanted topics.
    pub topic: usize,
    kind: Kind,
    fields: Vec<Field>,
}

enum Kind {
    Json(JsonPlan),
    JointState,
    Float64,
    /// Not decoded: only the time fields.
    Opaque,
}

/// A field of a topic, resolved for its channel's encoding.
enum Field {
    LogTime,
    PublishTime,
    Json(JsonField),
    Joint(JointField),
    Data,
}

/// The reusable buffers of decoding.
#[derive(Default)]
pub(super) struct Scratch {
    joint: JointState,
    json: Captured,
    float: f64,
}

/// Why a message could not be decoded.
pub(super) enum DecodeError {
    /// The message is malformed.
    Message(String),
    /// A field has no value: (field, why).
    Field(usize, String),
}

/// Why a channel cannot serve its topic's fields.
pub(super) enum RouteError {
    Undecodable(String),
    UnknownField { field: String, available: String },
}

/// How `channel`'s messages serve the fields of `topic`.
pub(super) fn route(t: usize, topic: &Topic, channel: &ChannelInfo) -> Result<Route, RouteError> {
    let schema = channel.schema.as_deref().unwrap_or("");
    let kind = match channel.encoding.as_str() {
        "json" => Kind::Json(JsonPlan::default()),
        "cdr" if JOINT_STATE.contains(&schema) => Kind::JointState,
        "cdr" if FLOAT64.contains(&schema) => Kind::Float64,
        _ => Kind::Opaque,
    };
    let mut route = Route {
        topic: t,
        kind,
        fields: Vec::with_capacity(topic.fields.len()),
    };
    for name in &topic.fields {
        let field = route.field(name, &topic.name, channel)?;
        route.fields.push(field);
    }
    Ok(route)
}

impl Route {
    fn field(
        &mut self,
        name: &str,
        topic: &str,
        channel: &ChannelInfo,
    ) -> Result<Field, RouteError> {
        match name {
            "log_time" => return Ok(Field::LogTime),
            "publish_time" => return Ok(Field::PublishTime),
            _ => {}
        }
        let unknown = |fields: &[&str]| {
            let columns: Vec<String> = fields.iter().map(|f| format!("{topic}.{f}")).collect();
            RouteError::UnknownField {
                field: name.to_owned(),
                available: listed(columns.iter().map(String::as_str)),
            }
        };
        match &mut self.kind {
            Kind::Json(plan) => Ok(Field::Json(plan.add(name))),
            Kind::JointState => joint_field(name).map(Field::Joint).ok_or_else(|| {
                unknown(&[
                    "log_time",
                    "publish_time",
                    "header.stamp",
                    "header.stamp.sec",
                    "header.stamp.nanosec",
                    "position.<joint>",
                    "position[<i>]",
                    "velocity.<joint>",
                    "velocity[<i>]",
                    "effort.<joint>",
                    "effort[<i>]",
                ])
            }),
            Kind::Float64 if name == "data" => Ok(Field::Data),
            Kind::Float64 => Err(unknown(&["log_time", "publish_time", "data"])),
            Kind::Opaque => Err(RouteError::Undecodable(format!(
                "column `{topic}.{name}`: the messages of `{topic}` are `{}`{}, which this reader \
                 does not decode (it decodes JSON, and ROS 2 CDR sensor_msgs/msg/JointState and \
                 std_msgs/msg/Float64); of this topic, only `{topic}.log_time` and \
                 `{topic}.publish_time` can be read",
                channel.encoding,
                channel
                    .schema
                    .as_deref()
                    .map_or_else(String::new, |s| format!(" (schema `{s}`)")),
            ))),
        }
    }
}

/// Decodes `message` (routed by `route`) into `values`, the values of its topic's fields.
pub(super) fn decode(
    route: &Route,
    scratch: &mut Scratch,
    message: &Message<'_>,
    values: &mut [f64],
) -> Result<(), DecodeError> {
    let data: &[u8] = &message.data;
    match &route.kind {
        Kind::Json(plan) => scratch
            .json
            .read(plan, data)
            .map_err(DecodeError::Message)?,
        Kind::JointState => scratch
            .joint
            .decode(data)
            .map_err(|e| DecodeError::Message(e.to_string()))?,
        Kind::Float64 => {
            scratch.float =
                cdr::decode_float64(data).map_err(|e| DecodeError::Message(e.to_string()))?;
        }
        Kind::Opaque => {}
    }
    for (i, (field, value)) in route.fields.iter().zip(values.iter_mut()).enumerate() {
        *value = scratch
            .value(field, message)
            .map_err(|why| DecodeError::Field(i, why))?;
    }
    Ok(())
}

impl Scratch {
    /// The value of `field` in the message just decoded.
    fn value(&self, field: &Field, message: &Message<'_>) -> Result<f64, String> {
        match field {
            Field::LogTime => Ok(seconds(message.log_time)),
            Field::PublishTime => Ok(seconds(message.publish_time)),
            Field::Data => Ok(self.float),
            Field::Joint(f) => joint_value(&self.joint, f),
            Field::Json(f) => self.json.value(f),
        }
    }
}
