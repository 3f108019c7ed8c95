//! The EvoLogics S2C AT command interface (firmware 1.7 and later) over TCP.
//!
//! - [`codec`]: the protocol without I/O — commands encoded, the modem's output parsed incrementally.
//! - [`url`]: `evologics://HOST:PORT` (port 9200 by default).
//! - [`driver`] (feature `tcp`): [`EvoLogicsModem`], the [`crate::Modem`] whose I/O runs on a tokio task.
//! - [`sim`] (feature `tcp`): a loopback simulator of several modems speaking the same protocol, with fault
//!   injection.

pub mod codec;
#[doc(hidden)]
pub mod fuzzing;
pub mod url;

#[cfg(feature = "tcp")]
pub mod driver;
#[cfg(feature = "tcp")]
pub mod sim;

pub use url::{DEFAULT_PORT, Endpoint, UrlError, parse_url};

#[cfg(feature = "tcp")]
pub use driver::{DriverConfig, DriverError, DriverStats, EvoLogicsModem};
