//! CLEVR's JSON program form: a list of nodes
//! `{"function": "filter_color", "inputs": [1], "value_inputs": ["red"]}`
//! (the older `type`/`side_inputs` spelling is read too).

use super::{Node, Op, Program};

/// A CLEVR JSON program that cannot be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid CLEVR program: {0}")]
pub struct ClevrJsonError(pub String);

#[derive(serde::Serialize, serde::Deserialize)]
struct JsonNode {
    #[serde(alias = "type")]
    function: String,
    #[serde(default)]
    inputs: Vec<usize>,
    #[serde(default, alias = "side_inputs")]
    value_inputs: Vec<String>,
}

impl Program {
    /// The program as CLEVR JSON nodes.
    pub fn to_clevr_json(&self) -> serde_json::Value {
        let nodes: Vec<JsonNode> = self
            .nodes()
            .iter()
            .map(|n| JsonNode {
                function: n.op.function_name(),
                inputs: n.inputs().iter().map(|&i| i as usize).collect(),
                value_inputs: n.op.value_input().map(|v| vec![v.to_string()]).unwrap_or_default(),
            })
            .collect();
        serde_json::to_value(nodes).expect("serialisable")
    }

    /// Read a CLEVR JSON program (a list of nodes, or an object with a `program` field).
    pub fn from_clevr_json(text: &str) -> Result<Program, ClevrJsonError> {
        let v: serde_json::Value = serde_json::from_str(text).map_err(|e| ClevrJsonError(e.to_string()))?;
        let list = match v {
            serde_json::Value::Object(mut o) => {
                o.remove("program").ok_or_else(|| ClevrJsonError("no `program` field".into()))?
            }
            v => v,
        };
        let nodes: Vec<JsonNode> = serde_json::from_value(list).map_err(|e| ClevrJsonError(e.to_string()))?;
        let mut out = Vec::with_capacity(nodes.len());
        for (i, n) in nodes.iter().enumerate() {
            let op = Op::from_name(&n.function, n.value_inputs.first().map(String::as_str))
                .map_err(|e| ClevrJsonError(format!("node {i}: {e}")))?;
            if n.inputs.len() != op.arity() {
                return Err(ClevrJsonError(format!(
                    "node {i} ({op}) has {} inputs, needs {}",
                    n.inputs.len(),
                    op.arity()
                )));
            }
            let mut inputs = [0u16; 2];
            for (k, &x) in n.inputs.iter().enumerate() {
                inputs[k] =
                    u16::try_from(x).map_err(|_| ClevrJsonError(format!("node {i}: input {x} out of range")))?;
            }
            out.push(Node { op, inputs });
        }
        Program::from_nodes(out).map_err(|e| ClevrJsonError(e.to_string()))
    }
}
