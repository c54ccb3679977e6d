//! The parameter protocol (PARAM_REQUEST_LIST, PARAM_REQUEST_READ, PARAM_SET, PARAM_VALUE)
//! over a store the owner implements. Every value travels as MAV_PARAM_TYPE_REAL32.

use mavlink_core::MavHeader;
use mavlink_core::types::CharArray;

use super::Identity;
use crate::common::{MavMessage, MavParamType, PARAM_VALUE_DATA};

/// The parameters as the owner keeps them, indexed `0..count()`.
pub trait ParamStore {
    /// How many parameters there are.
    fn count(&self) -> usize;
    /// The name of parameter `index` (at most 16 characters go on the wire).
    fn name(&self, index: usize) -> Option<&str>;
    /// The index of the parameter called `name`.
    fn index_of(&self, name: &str) -> Option<usize>;
    /// The current value of parameter `index`.
    fn value(&self, index: usize) -> Option<f32>;
}

/// A PARAM_SET for a known parameter: the owner validates and applies it, then answers with
/// [`ParamServer::value_message`] (carrying the new value, or the unchanged one if refused).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamSetRequest {
    /// The parameter.
    pub index: usize,
    /// The value asked for.
    pub value: f32,
}

/// What a received message asks of the owner.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamEvent {
    /// Validate and apply a new value, then send its PARAM_VALUE.
    Set(ParamSetRequest),
    /// A read or set named a parameter we do not have. Nothing was answered (as PX4 does);
    /// the owner may send a STATUSTEXT.
    UnknownName(String),
    /// A read asked for an index we do not have. Nothing was answered.
    UnknownIndex(i16),
}

/// Answers parameter requests; paces a full list over successive [`ParamServer::poll`] calls.
#[derive(Debug)]
pub struct ParamServer {
    identity: Identity,
    next_listed: Option<usize>,
}

/// The name in a 16-byte parameter id: up to the first NUL, or all 16 bytes.
fn decode_name(id: &CharArray<16>) -> Option<&str> {
    id.to_str().ok()
}

impl ParamServer {
    /// A server answering as `identity`.
    pub fn new(identity: Identity) -> Self {
        Self {
            identity,
            next_listed: None,
        }
    }

    /// Whether a list is still being sent.
    pub fn listing(&self) -> bool {
        self.next_listed.is_some()
    }

    /// Handles one received message (others than the parameter requests are ignored), pushing
    /// any immediate answer to `out`.
    pub fn handle(
        &mut self,
        store: &impl ParamStore,
        _header: &MavHeader,
        message: &MavMessage,
        out: &mut Vec<MavMessage>,
    ) -> Option<ParamEvent> {
        match message {
            MavMessage::PARAM_REQUEST_LIST(m)
                if self.identity.is_target(m.target_system, m.target_component) =>
            {
                // A new request restarts the list: the ground station lost track of the last.
                self.next_listed = (store.count() > 0).then_some(0);
                None
            }
            MavMessage::PARAM_REQUEST_READ(m)
                if self.identity.is_target(m.target_system, m.target_component) =>
            {
                let index = if m.param_index < 0 {
                    let name = decode_name(&m.param_id).unwrap_or_default();
                    match store.index_of(name) {
                        Some(index) => index,
                        None => return Some(ParamEvent::UnknownName(name.to_string())),
                    }
                } else {
                    usize::try_from(m.param_index).expect("non-negative")
                };
                match self.value_message(store, index) {
                    Some(value) => {
                        out.push(value);
                        None
                    }
                    None => Some(ParamEvent::UnknownIndex(m.param_index)),
                }
            }
            MavMessage::PARAM_SET(m)
                if self.identity.is_target(m.target_system, m.target_component) =>
            {
                let name = decode_name(&m.param_id).unwrap_or_default();
                Some(match store.index_of(name) {
                    Some(index) => ParamEvent::Set(ParamSetRequest {
                        index,
                        value: m.param_value,
                    }),
                    None => ParamEvent::UnknownName(name.to_string()),
                })
            }
            _ => None,
        }
    }

    /// Sends at most `max` more parameters of a requested list.
    pub fn poll(&mut self, store: &impl ParamStore, max: usize, out: &mut Vec<MavMessage>) {
        for _ in 0..max {
            let Some(index) = self.next_listed else {
                return;
            };
            if let Some(value) = self.value_message(store, index) {
                out.push(value);
            }
            self.next_listed = Some(index + 1).filter(|next| *next < store.count());
        }
    }

    /// The PARAM_VALUE for parameter `index` with its current value, or `None` for an index
    /// the store does not have.
    pub fn value_message(&self, store: &impl ParamStore, index: usize) -> Option<MavMessage> {
        let name = store.name(index)?;
        let value = store.value(index)?;
        Some(MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
            param_value: value,
            param_count: u16::try_from(store.count()).unwrap_or(u16::MAX),
            param_index: u16::try_from(index).ok()?,
            // Truncated to 16 bytes; a 16-character name has no NUL.
            param_id: CharArray::from(name),
            param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::common::{PARAM_REQUEST_LIST_DATA, PARAM_REQUEST_READ_DATA, PARAM_SET_DATA};
    use crate::gcs::test_util::{ME, gcs};

    struct Store(Vec<(&'static str, f32)>);

    impl ParamStore for Store {
        fn count(&self) -> usize {
            self.0.len()
        }
        fn name(&self, index: usize) -> Option<&str> {
            self.0.get(index).map(|p| p.0)
        }
        fn index_of(&self, name: &str) -> Option<usize> {
            self.0.iter().position(|p| p.0 == name)
        }
        fn value(&self, index: usize) -> Option<f32> {
            self.0.get(index).map(|p| p.1)
        }
    }

    fn store() -> Store {
        Store(vec![
            ("MPC_HORIZON", 20.0),
            ("LQR_Q_THETA_RATE", 0.5), // exactly 16 characters
            ("BAT_LOW_V", 21.0),
        ])
    }

    fn value(m: &MavMessage) -> &PARAM_VALUE_DATA {
        match m {
            MavMessage::PARAM_VALUE(v) => v,
            other => panic!("{other:?}"),
        }
    }

    fn read(index: i16, name: &str) -> MavMessage {
        MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
            param_index: index,
            target_system: 1,
            target_component: 1,
            param_id: name.into(),
        })
    }

    #[test]
    fn a_list_is_paced_and_complete() {
        let (store, mut server, mut out) = (store(), ParamServer::new(ME), Vec::new());
        let list = MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 0,
        });
        assert_eq!(server.handle(&store, &gcs(), &list, &mut out), None);
        assert!(out.is_empty());
        server.poll(&store, 2, &mut out);
        assert_eq!(out.len(), 2);
        assert!(server.listing());
        server.poll(&store, 2, &mut out);
        assert_eq!(out.len(), 3);
        assert!(!server.listing());
        for (i, m) in out.iter().enumerate() {
            let v = value(m);
            assert_eq!((usize::from(v.param_index), v.param_count), (i, 3));
            assert_eq!(v.param_type, MavParamType::MAV_PARAM_TYPE_REAL32);
        }
        let v = value(&out[1]);
        assert_eq!(&v.param_id[..], b"LQR_Q_THETA_RATE", "16 bytes, no NUL");
        assert_eq!(v.param_id.to_str().unwrap(), "LQR_Q_THETA_RATE");
    }

    #[test]
    fn reads_by_name_and_by_index() {
        let (store, mut server, mut out) = (store(), ParamServer::new(ME), Vec::new());
        server.handle(&store, &gcs(), &read(-1, "LQR_Q_THETA_RATE"), &mut out);
        server.handle(&store, &gcs(), &read(2, ""), &mut out);
        assert_eq!(value(&out[0]).param_value, 0.5);
        assert_eq!(value(&out[1]).param_id.to_str().unwrap(), "BAT_LOW_V");
        let unknown = server.handle(&store, &gcs(), &read(-1, "NOPE"), &mut out);
        assert_eq!(unknown, Some(ParamEvent::UnknownName("NOPE".into())));
        let unknown = server.handle(&store, &gcs(), &read(3, ""), &mut out);
        assert_eq!(unknown, Some(ParamEvent::UnknownIndex(3)));
        assert_eq!(out.len(), 2, "no answer for unknown parameters");
    }

    #[test]
    fn a_set_is_handed_to_the_owner() {
        let (store, mut server, mut out) = (store(), ParamServer::new(ME), Vec::new());
        let set = |name: &str, target_system| {
            MavMessage::PARAM_SET(PARAM_SET_DATA {
                param_value: 30.0,
                target_system,
                target_component: 1,
                param_id: name.into(),
                param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
            })
        };
        let event = server.handle(&store, &gcs(), &set("MPC_HORIZON", 1), &mut out);
        assert_eq!(
            event,
            Some(ParamEvent::Set(ParamSetRequest {
                index: 0,
                value: 30.0
            }))
        );
        assert!(out.is_empty(), "the owner answers after applying");
        assert_eq!(
            server.handle(&store, &gcs(), &set("MPC_HORIZON", 2), &mut out),
            None
        );
        let event = server.handle(&store, &gcs(), &set("NOPE", 0), &mut out);
        assert_eq!(event, Some(ParamEvent::UnknownName("NOPE".into())));
    }

    #[test]
    fn requests_for_other_components_are_ignored() {
        let (store, mut server, mut out) = (store(), ParamServer::new(ME), Vec::new());
        let list = MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 100,
        });
        server.handle(&store, &gcs(), &list, &mut out);
        server.poll(&store, 10, &mut out);
        assert!(out.is_empty());
    }
}
