//! The ground station: MAVLink endpoints that pymavlink, MAVSDK, MAVProxy and QGroundControl
//! talk to. Each endpoint is a thread with its own transport and its own hub client; the
//! protocol logic is `link::gcs`, the wiring to the core is here.

mod commands;
mod endpoint;
mod mission;
mod params;
mod vehicle;

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;

use link::{Address, LinkError, SigningKey};

pub use commands::{Context, Plan, plan};
pub use endpoint::{EndpointConfig, LinkReport};
pub use mission::{MissionPath, mission_path};
pub use params::ParamMirror;
pub use vehicle::{COMPONENT_ID, SYSTEM_ID};

use crate::Params;
use crate::hub::Hub;

/// Samples a ground-station link may fall behind by before the hub drops and counts (a second
/// of ticks at 1 kHz).
const QUEUE: usize = 1024;

/// Where ground stations connect, and how.
#[derive(Debug, Clone, Default)]
pub struct GcsOptions {
    /// The endpoints (`--gcs`).
    pub endpoints: Vec<Address>,
    /// Signing key (`--gcs-key`).
    pub key: Option<SigningKey>,
    /// The parameter file PREFLIGHT_STORAGE saves to and loads from (`--params`).
    pub param_file: Option<PathBuf>,
}

/// Running ground-station links.
#[derive(Debug)]
pub struct GroundStations {
    links: Vec<(String, JoinHandle<Option<LinkReport>>)>,
    stop: Arc<AtomicBool>,
}

/// Whether SETUP_SIGNING may come over an address: a link on this machine, not a radio.
fn secure(address: &Address) -> bool {
    match address {
        Address::Udp { host, .. } | Address::TcpIn { host, .. } => {
            host == "localhost" || host.starts_with("127.") || host == "::1"
        }
        Address::Serial { .. } => false,
    }
}

/// Gives the calling thread a lower scheduling priority (nice 10), so that on a loaded
/// companion computer the control loop wins the CPU over a busy ground-station link.
fn lower_priority() {
    #[cfg(target_os = "linux")]
    {
        // SAFETY: setpriority only reads its arguments; on Linux, PRIO_PROCESS with 0 names the
        // calling thread alone.
        let rc = unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, 10) };
        if rc != 0 {
            tracing::debug!("cannot lower the ground-station thread's priority");
        }
    }
}

impl GroundStations {
    /// Opens every endpoint and starts its thread, each a client of `hub`; `taps` gives the
    /// taps of link `i` at `address` for a copy of its traffic (the flight log), if any.
    ///
    /// # Errors
    /// The first endpoint that cannot be opened (nothing is left running then).
    pub fn start(
        options: &GcsOptions,
        hub: &mut Hub,
        params: &Params,
        mut taps: impl FnMut(usize, &Address) -> Option<link::LinkTaps>,
    ) -> Result<Self, LinkError> {
        let stop = Arc::new(AtomicBool::new(false));
        let mut opened = Vec::new();
        for address in &options.endpoints {
            opened.push((address.clone(), link::open(address)?));
        }
        let mut links = Vec::new();
        for (i, (address, transport)) in opened.into_iter().enumerate() {
            let config = EndpointConfig {
                transport,
                address: address.to_string(),
                key: options.key.clone(),
                link_id: i as u8,
                secure: secure(&address),
                param_file: options.param_file.clone(),
                taps: taps(i, &address),
            };
            let client = hub.connect(QUEUE);
            let params = params.clone();
            let flag = stop.clone();
            let name = address.to_string();
            let handle = hub
                .watch()
                .spawn(&format!("gcs {name}"), None, move || {
                    lower_priority();
                    endpoint::Endpoint::new(config, client, params).serve(&flag)
                })
                .map_err(LinkError::Io)?;
            links.push((name, handle));
        }
        Ok(Self { links, stop })
    }

    /// Stops the links (they have said goodbye once the run ended) and returns their counts.
    pub fn finish(self) -> Vec<LinkReport> {
        self.stop.store(true, Ordering::Relaxed);
        self.links
            .into_iter()
            .map(|(address, handle)| {
                // A link that panicked was reported by the watch; its counters are gone.
                handle.join().ok().flatten().unwrap_or_else(|| LinkReport {
                    address,
                    ..LinkReport::default()
                })
            })
            .collect()
    }
}
