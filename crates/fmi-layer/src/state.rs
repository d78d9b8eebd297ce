//! The envelope of a serialised FMU state, the same for every model (little-endian):
//!
//! | offset | size | field |
//! | --- | --- | --- |
//! | 0 | 8 | magic number of the model ([`crate::StateFormat`]) |
//! | 8 | 4 | layout version of the model |
//! | 12 | 4 | flags, 0 |
//! | 16 | 8 | total length in bytes, header included |
//! | 24 | 8 | interface fingerprint: FNV-1a 64 of the GUID of the FMU that wrote it |
//! | 32 | 8 | model fingerprint (e.g. of the parameters), from [`crate::Model::encode`] |
//! | 40 | 8 | checksum: FNV-1a 64 of the body (offset 48 to the end) |
//! | 48 | … | body: phase, time, start time, stop time, then the model's part |
//!
//! The interface fingerprint keeps a state of another build (same byte layout, another
//! meaning) from being read as this one's.

use crate::codec::{Reader, Writer, fnv1a_64};
use crate::instance::{Core, Interface, interface_fingerprint};
use crate::logging::Compact;
use crate::machine::Phase;
use crate::{Context, Model};

const HEADER_LEN: usize = 48;

pub(crate) fn serialize<M: Model>(core: &Core<M>) -> Vec<u8> {
    let format = M::info().state_format;
    let mut body = Writer::default();
    body.u32(core.phase.code() as u32);
    body.f64(core.time);
    body.f64(core.start_time);
    body.u8(core.stop_time.is_some() as u8);
    body.f64(core.stop_time.unwrap_or(0.0));
    let fingerprint = core.model.encode(&mut body);
    let total = HEADER_LEN + body.buf.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(&format.magic);
    out.extend_from_slice(&format.version.to_le_bytes());
    out.extend_from_slice(&0u32.to_le_bytes());
    out.extend_from_slice(&(total as u64).to_le_bytes());
    out.extend_from_slice(&interface_fingerprint::<M>().to_le_bytes());
    out.extend_from_slice(&fingerprint.to_le_bytes());
    out.extend_from_slice(&fnv1a_64(&body.buf).to_le_bytes());
    out.extend_from_slice(&body.buf);
    out
}

/// What the layer itself never writes, checked after decoding.
fn check_times(
    phase: Phase,
    time: f64,
    start_time: f64,
    stop_time: Option<f64>,
) -> Result<(), String> {
    if !(time.is_finite() && start_time.is_finite()) {
        return Err("serialised state holds non-finite times".into());
    }
    if let Some(stop) = stop_time
        && !(stop.is_finite() && stop >= start_time)
    {
        return Err(format!(
            "serialised state holds stop time {stop} before its start time {start_time}",
            stop = Compact(stop),
            start_time = Compact(start_time)
        ));
    }
    if time < start_time {
        return Err(format!(
            "serialised state holds time {time} before its start time {start_time}",
            time = Compact(time),
            start_time = Compact(start_time)
        ));
    }
    // fmi2DoStep never returns fmi2Pending, and Fatal is never entered.
    if matches!(
        phase,
        Phase::StepInProgress | Phase::StepCanceled | Phase::Fatal
    ) {
        return Err(format!(
            "serialised state is in state {phase:?}, which this FMU never enters"
        ));
    }
    Ok(())
}

/// Parses a serialised state; `current` is the instance's model (see [`Model::decode`]).
pub(crate) fn deserialize<M: Model>(
    bytes: &[u8],
    current: &M,
    kind: Interface,
) -> Result<Core<M>, String> {
    let format = M::info().state_format;
    if bytes.len() < HEADER_LEN {
        return Err(format!(
            "serialised state is {} bytes, shorter than its {HEADER_LEN}-byte header",
            bytes.len()
        ));
    }
    let mut h = Reader::new(&bytes[..HEADER_LEN]);
    let mut magic = [0u8; 8];
    for m in &mut magic {
        *m = h.u8()?;
    }
    if magic != format.magic {
        return Err(format!(
            "not a {} FMU state (bad magic number)",
            M::info().identifier
        ));
    }
    let version = h.u32()?;
    if version != format.version {
        return Err(format!(
            "serialised state has layout version {version}; this FMU reads version {}",
            format.version
        ));
    }
    let reserved = h.u32()?;
    if reserved != 0 {
        return Err(format!("serialised state has unknown flags {reserved:#x}"));
    }
    let total = h.u64()?;
    let interface = h.u64()?;
    let fingerprint = h.u64()?;
    let checksum = h.u64()?;
    if interface != interface_fingerprint::<M>() {
        return Err(format!(
            "serialised state comes from another build of the FMU (interface fingerprint {interface:#018x}, this build {:#018x}): its variables or start values differ",
            interface_fingerprint::<M>()
        ));
    }
    if total < HEADER_LEN as u64 || total > bytes.len() as u64 {
        return Err(format!(
            "serialised state is truncated: header says {total} bytes, buffer has {}",
            bytes.len()
        ));
    }
    // Bytes after `total` (a larger buffer than needed) are not part of the state.
    let body = &bytes[HEADER_LEN..total as usize];
    if fnv1a_64(body) != checksum {
        return Err("serialised state is corrupted (checksum mismatch)".into());
    }
    let mut r = Reader::new(body);
    let phase_code = r.u32()?;
    let phase = u16::try_from(phase_code)
        .ok()
        .and_then(Phase::from_code)
        .ok_or_else(|| format!("invalid phase {phase_code}"))?;
    let time = r.f64()?;
    let start_time = r.f64()?;
    let has_stop = r.bool()?;
    let stop = r.f64()?;
    let stop_time = has_stop.then_some(stop);
    let cx = Context {
        phase,
        time,
        start_time,
        interface: kind,
    };
    let model = current.decode(&mut r, fingerprint, &cx)?;
    r.finish()?;
    check_times(phase, time, start_time, stop_time)?;
    Ok(Core {
        phase,
        interface: kind,
        start_time,
        stop_time,
        time,
        model,
    })
}
