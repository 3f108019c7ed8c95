//! rmw_zenoh's naming (Jazzy and later, `docs/design.md` of rmw_zenoh): data keys, liveliness tokens of
//! the ROS graph, the QoS string of a token and the attachment every sample carries. Pure: strings and
//! bytes only.
//!
//! - Data key: `<domain>/<topic without its leading />/<pkg>::msg::dds_::<Type>_/<RIHS01 hash>`.
//! - Token: `@ros2_lv/<domain>/<session zid>/<node id>/<entity id>/<kind>/<enclave>/<namespace>/<node>`
//!   and, for a publisher (`MP`) or subscription (`MS`), `/<topic>/<type>/<hash>/<qos>`, where every
//!   name has its `/` replaced by `%` and an empty name is `%`.
//! - Attachment: sequence number (i64 LE), source timestamp [ns since the Unix epoch] (i64 LE), the GID's
//!   length as a LEB128 varint (16: one byte) and the 16-byte GID: 33 bytes.

use super::msgs::RosType;

/// The admin space of the ROS graph's tokens.
pub const ADMIN_SPACE: &str = "@ros2_lv";
/// Bytes of a GID (rmw's `RMW_GID_STORAGE_SIZE` in Jazzy).
pub const GID_LEN: usize = 16;
/// Bytes of an attachment.
pub const ATTACHMENT_LEN: usize = 8 + 8 + 1 + GID_LEN;

/// A graph entity's kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EntityKind {
    /// A node (`NN`).
    Node,
    /// A publisher (`MP`).
    Publisher,
    /// A subscription (`MS`).
    Subscription,
}

impl EntityKind {
    /// The token's code.
    pub fn code(self) -> &'static str {
        match self {
            EntityKind::Node => "NN",
            EntityKind::Publisher => "MP",
            EntityKind::Subscription => "MS",
        }
    }
}

/// The QoS of every endpoint of the testbed, written out in full in its token: RELIABLE (1), VOLATILE (2),
/// KEEP_LAST (1) of depth 10, deadline, lifespan and liveliness at their defaults (empty fields).
pub const QOS: &str = "1:2:1,10:,:,:,,";

/// `name` with `/` replaced by `%`; `%` alone for an empty name.
pub fn mangle(name: &str) -> String {
    if name.is_empty() { "%".to_string() } else { name.replace('/', "%") }
}

/// The data key of `topic` (absolute, e.g. `/t1/auv1/odom`) of type `ty` in `domain`.
pub fn data_key(domain: u32, topic: &str, ty: &RosType) -> String {
    format!("{domain}/{}/{}/{}", topic.trim_start_matches('/'), ty.dds_name(), ty.hash)
}

/// A node of the graph: where its tokens are rooted.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeName {
    /// Domain.
    pub domain: u32,
    /// The session's Zenoh id (lowercase hex).
    pub zid: String,
    /// The node's id in its session.
    pub node_id: u32,
    /// Namespace (`/t1`).
    pub namespace: String,
    /// Name (`auvtb_plant`).
    pub name: String,
}

impl NodeName {
    fn prefix(&self, entity_id: u32, kind: EntityKind) -> String {
        format!(
            "{ADMIN_SPACE}/{}/{}/{}/{entity_id}/{}/%/{}/{}",
            self.domain,
            self.zid,
            self.node_id,
            kind.code(),
            mangle(&self.namespace),
            mangle(&self.name)
        )
    }

    /// The node's own token (its entity id is its node id).
    pub fn node_token(&self) -> String {
        self.prefix(self.node_id, EntityKind::Node)
    }

    /// The token of endpoint `entity_id` of this node on `topic` with type `ty`.
    pub fn endpoint_token(&self, entity_id: u32, kind: EntityKind, topic: &str, ty: &RosType) -> String {
        format!("{}/{}/{}/{}/{QOS}", self.prefix(entity_id, kind), mangle(topic), ty.dds_name(), ty.hash)
    }
}

/// The GID of endpoint `entity_id` of a session: FNV-1a 64 ([`crate::runtime::net::digest`]'s) of the
/// session id followed by the entity id, then of the two the other way round (unique per endpoint, stable
/// for a session).
pub fn gid(zid: &str, entity_id: u32) -> [u8; GID_LEN] {
    let fnv1a = crate::runtime::net::digest::fnv1a;
    let id = entity_id.to_le_bytes();
    let mut g = [0u8; GID_LEN];
    g[..8].copy_from_slice(&fnv1a(&[zid.as_bytes(), &id].concat()).to_le_bytes());
    g[8..].copy_from_slice(&fnv1a(&[&id[..], zid.as_bytes()].concat()).to_le_bytes());
    g
}

/// The attachment of a sample.
pub fn attachment(seq: i64, source_timestamp_ns: i64, gid: &[u8; GID_LEN]) -> [u8; ATTACHMENT_LEN] {
    let mut a = [0u8; ATTACHMENT_LEN];
    a[..8].copy_from_slice(&seq.to_le_bytes());
    a[8..16].copy_from_slice(&source_timestamp_ns.to_le_bytes());
    a[16] = GID_LEN as u8;
    a[17..].copy_from_slice(gid);
    a
}

/// A topic's parts, read back from a data key: (domain, topic with its leading `/`, DDS type name, hash).
pub fn parse_data_key(key: &str) -> Option<(u32, String, &str, &str)> {
    let mut rev = key.rsplitn(3, '/');
    let (hash, ty, rest) = (rev.next()?, rev.next()?, rev.next()?);
    let (domain, topic) = rest.split_once('/')?;
    Some((domain.parse().ok()?, format!("/{topic}"), ty, hash))
}

#[cfg(test)]
mod tests {
    use super::super::msgs::{ODOMETRY, WRENCH_STAMPED};
    use super::*;

    fn node() -> NodeName {
        NodeName {
            domain: 0,
            zid: "aac3178e146ba6f1fc6e6a4085e77f21".into(),
            node_id: 0,
            namespace: "/t1".into(),
            name: "auvtb_plant".into(),
        }
    }

    #[test]
    fn data_keys_follow_the_rmw_zenoh_grammar() {
        assert_eq!(
            data_key(0, "/t1/auv3/odom", &ODOMETRY),
            "0/t1/auv3/odom/nav_msgs::msg::dds_::Odometry_/RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0"
        );
        let k = data_key(7, "/t1/auv3/cmd_wrench", &WRENCH_STAMPED);
        assert_eq!(
            parse_data_key(&k),
            Some((
                7,
                "/t1/auv3/cmd_wrench".to_string(),
                "geometry_msgs::msg::dds_::WrenchStamped_",
                WRENCH_STAMPED.hash
            ))
        );
        assert_eq!(parse_data_key("x/y"), None);
        assert_eq!(parse_data_key("zero/t/ty/h"), None);
    }

    #[test]
    fn tokens_mangle_names_and_carry_the_qos() {
        let n = node();
        assert_eq!(n.node_token(), "@ros2_lv/0/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%t1/auvtb_plant");
        assert_eq!(
            n.endpoint_token(4, EntityKind::Publisher, "/t1/auv3/odom", &ODOMETRY),
            format!(
                "@ros2_lv/0/aac3178e146ba6f1fc6e6a4085e77f21/0/4/MP/%/%t1/auvtb_plant/%t1%auv3%odom/nav_msgs::msg::dds_::Odometry_/{}/1:2:1,10:,:,:,,",
                ODOMETRY.hash
            )
        );
        assert_eq!(mangle(""), "%");
    }

    #[test]
    fn an_attachment_is_33_bytes_in_the_documented_order() {
        let g = gid("abc", 1);
        let a = attachment(5, 1_000_000_007, &g);
        assert_eq!(a.len(), 33);
        assert_eq!(&a[..8], &[5, 0, 0, 0, 0, 0, 0, 0]);
        assert_eq!(&a[8..16], &1_000_000_007i64.to_le_bytes());
        assert_eq!(a[16], 16);
        assert_eq!(&a[17..], &g);
        assert_ne!(gid("abc", 1), gid("abc", 2));
        assert_ne!(gid("abc", 1), gid("abd", 1));
    }
}
