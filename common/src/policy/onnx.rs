//! The deterministic actor as an ONNX model, written without Python or libtorch: what a
//! robot's ONNX Runtime (or tract, or TensorRT) runs in place of our Rust policy.
//!
//! The graph is the network of [`super::Policy::mean_actions`], tanh included:
//!
//! ```text
//! observation [batch, dim] ─ Gemm(fc0, transB) ─ Relu ─ … ─ Gemm(mean, transB) ─ Tanh ─ action [batch, 2]
//! ```
//!
//! (the log σ head is left out: a deployed policy acts deterministically). Its metadata
//! says how to feed it and read it, so that a model cannot silently meet the wrong
//! observation builder ([`ModelCard::check_observation`]):
//!
//! | key | value |
//! |---|---|
//! | `deadend.observation.layout` | the layout name, as in checkpoints (`clearance40-contact-46`) |
//! | `deadend.observation.slots` | the input's slot names in order, comma-separated |
//! | `deadend.action` | `v_hat,steer_hat` in [−1, 1]: v = v̂·v_max, steer = δ̂·steer_max |
//! | `deadend.action.v_max`, `deadend.action.steer_max` | m/s and rad |
//! | `deadend.robot` | the robot it was trained for (`RobotSpec`, JSON) |
//! | `deadend.policy_version` | the learner's policy version |

use super::PolicyWeights;
use super::checkpoint::{LoadError, TrainedPolicy, load_trained};
use super::onnx_proto::*;
use crate::sim::kinematics::RobotSpec;
use crate::sim::observation::Variant;
use prost::Message;
use std::collections::BTreeMap;
use std::path::Path;

/// Operator set 13: Gemm with a broadcast bias, Relu and Tanh as the exporter uses them.
pub const OPSET: i64 = 13;
/// ONNX IR version 8 (ONNX 1.10), read by ONNX Runtime ≥ 1.10 and tract.
pub const IR_VERSION: i64 = 8;
/// The graph's input and output names.
pub const INPUT: &str = "observation";
pub const OUTPUT: &str = "action";

pub const KEY_LAYOUT: &str = "deadend.observation.layout";
pub const KEY_SLOTS: &str = "deadend.observation.slots";
pub const KEY_ACTION: &str = "deadend.action";
pub const KEY_V_MAX: &str = "deadend.action.v_max";
pub const KEY_STEER_MAX: &str = "deadend.action.steer_max";
pub const KEY_ROBOT: &str = "deadend.robot";
pub const KEY_VERSION: &str = "deadend.policy_version";

#[derive(Debug, thiserror::Error)]
pub enum OnnxError {
    #[error("not an ONNX model: {0}")]
    Decode(#[from] prost::DecodeError),
    #[error("the model {0}")]
    Invalid(String),
    #[error(
        "the model was exported for observation layout {model:?} but is fed {fed:?}: \
         the observation builder must match the layout it was trained on"
    )]
    Layout { model: String, fed: String },
}

/// What a deadend ONNX model says about itself (from its metadata and input shape).
#[derive(Debug, Clone, PartialEq)]
pub struct ModelCard {
    pub layout: String,
    pub slots: Vec<String>,
    /// The input's width (its second dimension).
    pub obs_dim: usize,
    pub v_max: f64,
    pub steer_max: f64,
    pub policy_version: u64,
    /// Every metadata entry, ours and any other tool's.
    pub metadata: BTreeMap<String, String>,
}

impl ModelCard {
    /// Refuses to feed this model an observation layout other than its own.
    pub fn check_observation(&self, fed: Variant) -> Result<(), OnnxError> {
        if self.layout != fed.layout() || self.slots != fed.slot_names() {
            return Err(OnnxError::Layout {
                model: self.layout.clone(),
                fed: fed.layout().into(),
            });
        }
        Ok(())
    }

    /// The observation layout the model names, when this build knows it.
    pub fn observation(&self) -> Result<Variant, OnnxError> {
        let v = Variant::from_layout(&self.layout).ok_or_else(|| {
            OnnxError::Invalid(format!(
                "names observation layout {:?}, which this build does not know (it knows {})",
                self.layout,
                Variant::ALL.map(Variant::layout).join(", ")
            ))
        })?;
        self.check_observation(v)?;
        Ok(v)
    }
}

/// The ONNX model of `weights`, trained on `observation` for `robot`. Deterministic: the
/// same weights give the same bytes.
pub fn export(weights: &PolicyWeights, observation: Variant, robot: &RobotSpec) -> Vec<u8> {
    assert_eq!(
        weights.obs_dim,
        observation.dim(),
        "the network's inputs are the layout's"
    );
    let mut initializer = Vec::new();
    let mut node = Vec::new();
    let mut x = INPUT.to_string();
    let layers = weights
        .hidden
        .iter()
        .enumerate()
        .map(|(i, l)| (format!("fc{i}"), l))
        .chain([("mean".to_string(), &weights.mean)]);
    for (name, layer) in layers {
        let (w, b) = (format!("{name}.weight"), format!("{name}.bias"));
        initializer.push(tensor(&w, &[layer.outputs, layer.inputs], &layer.weight));
        initializer.push(tensor(&b, &[layer.outputs], &layer.bias));
        // y = x·Wᵀ + b, W stored [outputs][inputs] as torch's Linear stores it.
        let y = format!("{name}.out");
        node.push(NodeProto {
            input: vec![x, w, b],
            output: vec![y.clone()],
            name: format!("{name}.gemm"),
            op_type: "Gemm".into(),
            attribute: vec![AttributeProto {
                name: "transB".into(),
                r#type: ATTRIBUTE_INT,
                i: 1,
            }],
        });
        x = y;
        if name != "mean" {
            let relu = format!("{name}.relu");
            node.push(unary("Relu", &x, &relu));
            x = relu;
        }
    }
    node.push(unary("Tanh", &x, OUTPUT));
    let slots = observation.slot_names();
    let metadata = [
        (KEY_LAYOUT, observation.layout().to_string()),
        (KEY_SLOTS, slots.join(",")),
        (
            KEY_ACTION,
            "v_hat,steer_hat in [-1, 1]: v = v_hat * v_max (m/s), steer = steer_hat * steer_max (rad)".into(),
        ),
        (KEY_V_MAX, robot.max_speed.to_string()),
        (KEY_STEER_MAX, robot.max_steer.to_string()),
        (
            KEY_ROBOT,
            serde_json::to_string(robot).expect("a RobotSpec serialises"),
        ),
        (KEY_VERSION, weights.version.to_string()),
    ];
    let model = ModelProto {
        ir_version: IR_VERSION,
        opset_import: vec![OperatorSetIdProto {
            domain: String::new(),
            version: OPSET,
        }],
        producer_name: "deadend".into(),
        producer_version: env!("CARGO_PKG_VERSION").into(),
        domain: String::new(),
        model_version: weights.version as i64,
        doc_string: format!(
            "deadend SAC actor, deterministic: action = tanh(mu(observation)); observation layout {}",
            observation.layout()
        ),
        graph: Some(GraphProto {
            node,
            name: "deadend_actor".into(),
            initializer,
            doc_string: String::new(),
            input: vec![value_info(INPUT, weights.obs_dim, &slots.join(","))],
            output: vec![value_info(
                OUTPUT,
                weights.act_dim,
                "v_hat, steer_hat in [-1, 1]",
            )],
        }),
        metadata_props: metadata
            .into_iter()
            .map(|(key, value)| StringStringEntryProto {
                key: key.into(),
                value,
            })
            .collect(),
    };
    model.encode_to_vec()
}

/// The ONNX model of a learner checkpoint folder (`model.safetensors` and `meta.json`),
/// for the robot it was trained for (the simulator's JetAcker when its meta names none).
pub fn export_checkpoint(folder: &Path) -> Result<Vec<u8>, LoadError> {
    Ok(export_trained(&load_trained(folder)?))
}

/// The ONNX model of a checkpoint already read.
pub fn export_trained(trained: &TrainedPolicy) -> Vec<u8> {
    export(&trained.weights, trained.observation, &trained.robot)
}

/// Reads a model's card: its metadata and input width. A model without deadend's
/// metadata is refused by name.
pub fn describe(bytes: &[u8]) -> Result<ModelCard, OnnxError> {
    let model = ModelProto::decode(bytes)?;
    let metadata: BTreeMap<String, String> = model
        .metadata_props
        .into_iter()
        .map(|e| (e.key, e.value))
        .collect();
    let get = |key: &str| {
        metadata.get(key).cloned().ok_or_else(|| {
            OnnxError::Invalid(format!("has no metadata {key:?}: not exported by deadend"))
        })
    };
    let number = |key: &str| -> Result<f64, OnnxError> {
        get(key)?
            .parse()
            .map_err(|_| OnnxError::Invalid(format!("metadata {key:?} is not a number")))
    };
    let graph = model
        .graph
        .ok_or_else(|| OnnxError::Invalid("has no graph".into()))?;
    let input = graph
        .input
        .iter()
        .find(|i| i.name == INPUT)
        .ok_or_else(|| OnnxError::Invalid(format!("has no input {INPUT:?}")))?;
    let dims = input
        .r#type
        .as_ref()
        .and_then(|t| t.tensor_type.as_ref())
        .and_then(|t| t.shape.as_ref())
        .map(|s| s.dim.as_slice())
        .unwrap_or_default();
    let obs_dim = match dims {
        [
            _,
            Dimension {
                value: Some(DimensionValue::DimValue(d)),
            },
        ] if *d > 0 => *d as usize,
        _ => {
            return Err(OnnxError::Invalid(format!(
                "input {INPUT:?} is not [batch, width]"
            )));
        }
    };
    let slots: Vec<String> = get(KEY_SLOTS)?.split(',').map(String::from).collect();
    if slots.len() != obs_dim {
        return Err(OnnxError::Invalid(format!(
            "names {} observation slots for an input {obs_dim} wide",
            slots.len()
        )));
    }
    Ok(ModelCard {
        layout: get(KEY_LAYOUT)?,
        slots,
        obs_dim,
        v_max: number(KEY_V_MAX)?,
        steer_max: number(KEY_STEER_MAX)?,
        policy_version: number(KEY_VERSION)? as u64,
        metadata,
    })
}

fn tensor(name: &str, dims: &[usize], values: &[f32]) -> TensorProto {
    debug_assert_eq!(dims.iter().product::<usize>(), values.len());
    TensorProto {
        dims: dims.iter().map(|&d| d as i64).collect(),
        data_type: FLOAT,
        float_data: Vec::new(),
        name: name.into(),
        raw_data: values.iter().flat_map(|v| v.to_le_bytes()).collect(),
    }
}

fn unary(op: &str, input: &str, output: &str) -> NodeProto {
    NodeProto {
        input: vec![input.into()],
        output: vec![output.into()],
        name: output.into(),
        op_type: op.into(),
        attribute: Vec::new(),
    }
}

/// A float tensor `[batch, width]` with a free batch dimension.
fn value_info(name: &str, width: usize, doc: &str) -> ValueInfoProto {
    ValueInfoProto {
        name: name.into(),
        r#type: Some(TypeProto {
            tensor_type: Some(TensorTypeProto {
                elem_type: FLOAT,
                shape: Some(TensorShapeProto {
                    dim: vec![
                        Dimension {
                            value: Some(DimensionValue::DimParam("batch".into())),
                        },
                        Dimension {
                            value: Some(DimensionValue::DimValue(width as i64)),
                        },
                    ],
                }),
            }),
        }),
        doc_string: doc.into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::Dense;

    fn layer(inputs: usize, outputs: usize) -> Dense {
        Dense {
            inputs,
            outputs,
            weight: (0..inputs * outputs)
                .map(|i| (i as f32 * 0.1).sin())
                .collect(),
            bias: (0..outputs).map(|i| i as f32 * 0.01).collect(),
        }
    }

    fn weights(obs_dim: usize) -> PolicyWeights {
        PolicyWeights {
            incarnation: 0,
            version: 42,
            obs_dim,
            act_dim: 2,
            hidden: vec![layer(obs_dim, 8), layer(8, 8)],
            mean: layer(8, 2),
            log_std: layer(8, 2),
        }
    }

    #[test]
    fn the_card_reads_back_what_was_exported() {
        let v = Variant::ClearanceContact;
        let bytes = export(&weights(v.dim()), v, &RobotSpec::default());
        assert_eq!(bytes, export(&weights(v.dim()), v, &RobotSpec::default()));
        let card = describe(&bytes).unwrap();
        assert_eq!(card.layout, "clearance40-contact-46");
        assert_eq!(card.obs_dim, 46);
        assert_eq!(card.slots, v.slot_names());
        assert_eq!((card.v_max, card.steer_max), (1.0, 0.645));
        assert_eq!(card.policy_version, 42);
        assert_eq!(card.observation().unwrap(), v);
        card.check_observation(v).unwrap();
        let e = card.check_observation(Variant::Paper).unwrap_err();
        assert!(e.to_string().contains("paper-45"), "{e}");
        // The graph: two hidden Gemm+Relu, the mean's Gemm, the tanh; no log σ head.
        let model = ModelProto::decode(bytes.as_slice()).unwrap();
        let ops: Vec<_> = model
            .graph
            .as_ref()
            .unwrap()
            .node
            .iter()
            .map(|n| n.op_type.as_str())
            .collect();
        assert_eq!(ops, ["Gemm", "Relu", "Gemm", "Relu", "Gemm", "Tanh"]);
        assert_eq!(model.graph.unwrap().initializer.len(), 6);
    }

    #[test]
    fn foreign_or_damaged_models_are_refused_by_name() {
        let v = Variant::Paper;
        let bytes = export(&weights(v.dim()), v, &RobotSpec::default());
        assert!(matches!(
            describe(&bytes[..bytes.len() / 2]),
            Err(OnnxError::Decode(_))
        ));
        let mut model = ModelProto::decode(bytes.as_slice()).unwrap();
        model.metadata_props.retain(|e| e.key != KEY_LAYOUT);
        let e = describe(&model.encode_to_vec()).unwrap_err().to_string();
        assert!(e.contains(KEY_LAYOUT), "{e}");
        let mut model = ModelProto::decode(bytes.as_slice()).unwrap();
        for e in &mut model.metadata_props {
            if e.key == KEY_LAYOUT {
                e.value = "scan-history-90".into();
            }
        }
        let e = describe(&model.encode_to_vec())
            .unwrap()
            .observation()
            .unwrap_err();
        assert!(e.to_string().contains("scan-history-90"), "{e}");
    }
}
