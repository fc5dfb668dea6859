//! The configuration schema, defined once.
//!
//! Every configurable component (the plant, a controller, a quantizer, the
//! dead zone, a disturbance, an initial state) is one params struct declared
//! with `params!`: each field with its type, default, allowed values
//! ([`Rule`]) and a one-line doc. From that one declaration come the serde
//! form (the layout users write in TOML and in dotted paths: unknown keys
//! refused, missing keys defaulted), `Default`, the field-by-field
//! validation naming `{path}.{field}`, and the field table ([`FieldInfo`])
//! that the Python layer reads for its defaults, docs and ranges.
//!
//! Components that share a slot (every controller sits at `controller`) are
//! gathered by `kinds!` into one enum tagged by `kind`.
//!
//! Sequence elements are named 1-based (`controller.mu.3` is the paper's
//! mu_3), the same path `Scenario.set` accepts.

use serde::Serialize;

use crate::error::{FmError, FmResult, Num};

/// The values a field admits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "rule", rename_all = "snake_case")]
pub enum Rule {
    /// Anything of the field's type (a bool, a string, a table checked by its own rules).
    Any,
    /// A finite number.
    Finite,
    /// A finite number > 0.
    Positive,
    /// A finite number >= 0.
    NonNegative,
    /// A number in [lo, hi]; `zero_ok` also admits exactly 0. `unit` is
    /// appended to the range in messages.
    Range {
        lo: f64,
        hi: f64,
        zero_ok: bool,
        unit: &'static str,
    },
    /// A number in the half-open interval (lo, hi]; `hi_text` is hi as
    /// messages print it (`"1 - 1e-12"`), `why` the reason for the bound.
    AboveUpTo {
        lo: f64,
        hi: f64,
        hi_text: &'static str,
        why: &'static str,
    },
    /// An integer in [lo, hi].
    Int { lo: u64, hi: u64 },
    /// One of these names (checked when deserialised).
    OneOf { names: &'static [&'static str] },
    /// Finite values, one per grid node z_0..z_N (the length is checked
    /// against the grid when a run is built). The Python layer also takes a
    /// constant or a function of z here and evaluates it on the grid.
    Nodal,
}

impl Rule {
    /// The allowed values in words, as error messages end: "must be > 0".
    pub fn describe(&self) -> String {
        match *self {
            Rule::Any => "any value of its type".into(),
            Rule::Finite => "must be a finite number".into(),
            Rule::Positive => "must be > 0".into(),
            Rule::NonNegative => "must be >= 0".into(),
            Rule::Range {
                lo,
                hi,
                zero_ok,
                unit,
            } => {
                let mut s = format!("must lie in [{}, {}]", Num(lo), Num(hi));
                if !unit.is_empty() {
                    s.push(' ');
                    s.push_str(unit);
                }
                if zero_ok {
                    s.push_str(", or 0");
                }
                s
            }
            Rule::AboveUpTo {
                lo, hi_text, why, ..
            } => format!("must lie in ({}, {hi_text}]{why}", Num(lo)),
            Rule::Int { lo, hi: u64::MAX } => format!("must be an integer >= {lo}"),
            Rule::Int { lo, hi } => format!("must be an integer in [{lo}, {hi}]"),
            Rule::OneOf { names } => format!("must be one of {}", names.join(", ")),
            Rule::Nodal => "must be finite numbers, one per node z_0..z_N".into(),
        }
    }

    /// Checks one number against the rule.
    pub fn check(&self, name: &str, x: f64) -> FmResult<()> {
        let ok = match *self {
            Rule::Any | Rule::OneOf { .. } => true,
            Rule::Finite | Rule::Nodal => x.is_finite(),
            Rule::Positive => x.is_finite() && x > 0.0,
            Rule::NonNegative => x.is_finite() && x >= 0.0,
            Rule::Range {
                lo, hi, zero_ok, ..
            } => x.is_finite() && ((lo..=hi).contains(&x) || (zero_ok && x == 0.0)),
            Rule::AboveUpTo { lo, hi, .. } => x.is_finite() && x > lo && x <= hi,
            Rule::Int { lo, hi } => x >= lo as f64 && x <= hi as f64 && x.fract() == 0.0,
        };
        if ok {
            Ok(())
        } else if !x.is_finite() && !matches!(self, Rule::Any) {
            Err(FmError::invalid(name, Num(x), "must be a finite number"))
        } else {
            Err(FmError::invalid(name, Num(x), self.describe()))
        }
    }
}

/// One field of a params struct, as the Python layer and the error messages see it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FieldInfo {
    /// The key users write.
    pub name: &'static str,
    /// One line: what it is, with its unit.
    pub doc: &'static str,
    pub rule: Rule,
}

/// A params struct declared with `params!`.
pub trait Params: Default + Clone + Serialize + serde::de::DeserializeOwned {
    /// The struct's doc comment.
    const DOC: &'static str;
    /// Its fields, in declaration order.
    const FIELDS: &'static [FieldInfo];
    /// Checks every field's rule, then the struct's own rules across fields.
    /// `path` is where the struct sits (`"controller"`); errors name
    /// `{path}.{field}`.
    fn validate(&self, path: &str) -> FmResult<()>;
}

/// `"{path}.{name}"`, or `name` at the top level.
pub fn join(path: &str, name: &str) -> String {
    if path.is_empty() {
        name.to_string()
    } else {
        format!("{path}.{name}")
    }
}

/// A field value that a [`Rule`] can check.
pub trait Checked {
    fn check(&self, name: &str, rule: &Rule) -> FmResult<()>;
}

impl Checked for f64 {
    fn check(&self, name: &str, rule: &Rule) -> FmResult<()> {
        rule.check(name, *self)
    }
}

impl Checked for bool {
    fn check(&self, _: &str, _: &Rule) -> FmResult<()> {
        Ok(())
    }
}

impl Checked for String {
    fn check(&self, _: &str, _: &Rule) -> FmResult<()> {
        Ok(())
    }
}

impl Checked for Vec<String> {
    fn check(&self, _: &str, _: &Rule) -> FmResult<()> {
        Ok(())
    }
}

impl Checked for usize {
    fn check(&self, name: &str, rule: &Rule) -> FmResult<()> {
        match *rule {
            Rule::Int { lo, hi } if !(lo..=hi).contains(&(*self as u64)) => {
                Err(FmError::invalid(name, *self, rule.describe()))
            }
            _ => Ok(()),
        }
    }
}

impl Checked for u64 {
    fn check(&self, name: &str, rule: &Rule) -> FmResult<()> {
        (*self as usize).check(name, rule)
    }
}

/// Elements are named 1-based: `{name}.1`, `{name}.2`, ...
impl Checked for [f64] {
    fn check(&self, name: &str, rule: &Rule) -> FmResult<()> {
        for (i, x) in self.iter().enumerate() {
            rule.check(&format!("{name}.{}", i + 1), *x)?;
        }
        Ok(())
    }
}

impl<const N: usize> Checked for [f64; N] {
    fn check(&self, name: &str, rule: &Rule) -> FmResult<()> {
        self.as_slice().check(name, rule)
    }
}

impl Checked for Vec<f64> {
    fn check(&self, name: &str, rule: &Rule) -> FmResult<()> {
        self.as_slice().check(name, rule)
    }
}

/// Rows are named 1-based, then their elements: `{name}.2.5`.
impl Checked for Vec<Vec<f64>> {
    fn check(&self, name: &str, rule: &Rule) -> FmResult<()> {
        for (i, row) in self.iter().enumerate() {
            row.check(&format!("{name}.{}", i + 1), rule)?;
        }
        Ok(())
    }
}

impl<T: Checked> Checked for Option<T> {
    fn check(&self, name: &str, rule: &Rule) -> FmResult<()> {
        match self {
            Some(x) => x.check(name, rule),
            None => Ok(()),
        }
    }
}

/// The key of a field: its serde rename if it has one, else its name.
#[doc(hidden)]
#[macro_export]
macro_rules! __field_key {
    ($f:ident) => {
        stringify!($f)
    };
    ($f:ident $r:literal) => {
        $r
    };
}

/// Declares a params struct: fields with their type, default, [`Rule`] and
/// doc, and optionally a block of rules across fields. See the module docs.
///
/// ```ignore
/// params! {
///     /// PID baseline.
///     pub struct PidParams {
///         /// Proportional gain [N m/rad].
///         pub kp: f64 = 20.0, Rule::NonNegative;
///     }
///     check(self, path) { Ok(()) }
/// }
/// ```
#[macro_export]
macro_rules! params {
    (
        $(#[doc = $sdoc:literal])*
        pub struct $name:ident $(: $extra:ident)* {
            $(
                $(#[doc = $fdoc:literal])*
                $(#[key = $key:literal])?
                pub $field:ident : $ty:ty = $default:expr, $rule:expr;
            )*
        }
        $(check($self_:ident, $path:ident) $body:block)?
    ) => {
        $(#[doc = $sdoc])*
        // Field docs end in their units in brackets, which are text, not
        // links: the same text is the schema's, read by Python unescaped.
        #[allow(rustdoc::broken_intra_doc_links)]
        #[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize $(, $extra)*)]
        #[serde(deny_unknown_fields, default)]
        pub struct $name {
            $(
                $(#[doc = $fdoc])*
                $(#[serde(rename = $key)])?
                pub $field: $ty,
            )*
        }

        impl Default for $name {
            fn default() -> Self {
                $name { $($field: $default,)* }
            }
        }

        impl $crate::schema::Params for $name {
            const DOC: &'static str = concat!($($sdoc, "\n",)*);
            const FIELDS: &'static [$crate::schema::FieldInfo] = &[
                $($crate::schema::FieldInfo {
                    name: $crate::__field_key!($field $($key)?),
                    doc: concat!($($fdoc,)*),
                    rule: $rule,
                },)*
            ];
            #[allow(unused_variables, unreachable_code)]
            fn validate(&self, path: &str) -> $crate::FmResult<()> {
                $(
                    $crate::schema::Checked::check(
                        &self.$field,
                        &$crate::schema::join(path, $crate::__field_key!($field $($key)?)),
                        &$rule,
                    )?;
                )*
                $(return {
                    let $self_ = self;
                    let $path = path;
                    $body
                };)?
                Ok(())
            }
        }

        impl $crate::schema::Checked for $name {
            fn check(&self, name: &str, _: &$crate::schema::Rule) -> $crate::FmResult<()> {
                $crate::schema::Params::validate(self, name)
            }
        }
    };
}

/// What the Python layer learns of one kind: its tag, doc, fields and
/// defaults.
#[derive(Debug, Clone, Serialize)]
pub struct KindInfo<C> {
    pub kind: &'static str,
    pub doc: &'static str,
    pub fields: &'static [FieldInfo],
    /// The kind with every field at its default.
    pub default: C,
}

/// Gathers the params structs of one slot into an enum tagged by `kind`,
/// with `validate`, `kind()` and the catalogue of kinds. With `=> dyn
/// Trait`, every params struct implements `Trait` and `as_dyn()` hands out
/// the value as one, so a new kind is its struct, its impl and its line here.
#[macro_export]
macro_rules! kinds {
    (
        $(#[doc = $edoc:literal])*
        pub enum $name:ident $(: $extra:ident)* => dyn $tr:path {
            $( $(#[doc = $vdoc:literal])* $variant:ident($params:ty) = $tag:literal, )*
        }
    ) => {
        $crate::kinds! {
            $(#[doc = $edoc])*
            pub enum $name $(: $extra)* {
                $( $(#[doc = $vdoc])* $variant($params) = $tag, )*
            }
        }

        impl $name {
            /// The kind's own behaviour.
            pub fn as_dyn(&self) -> &dyn $tr {
                match self { $( $name::$variant(p) => p, )* }
            }
        }
    };
    (
        $(#[doc = $edoc:literal])*
        pub enum $name:ident $(: $extra:ident)* {
            $( $(#[doc = $vdoc:literal])* $variant:ident($params:ty) = $tag:literal, )*
        }
    ) => {
        $(#[doc = $edoc])*
        #[derive(Debug, Clone, PartialEq, serde::Serialize $(, $extra)*)]
        #[serde(tag = "kind")]
        pub enum $name {
            $( $(#[doc = $vdoc])* #[serde(rename = $tag)] $variant($params), )*
        }

        /// A table whose first key is `kind`; the rest are the kind's fields,
        /// read in place (so errors inside keep their path).
        impl<'de> serde::Deserialize<'de> for $name {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                struct V;
                impl<'de> serde::de::Visitor<'de> for V {
                    type Value = $name;
                    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                        f.write_str("a table whose first key is `kind`")
                    }
                    fn visit_map<A: serde::de::MapAccess<'de>>(
                        self,
                        mut map: A,
                    ) -> Result<$name, A::Error> {
                        use serde::de::Error;
                        const KINDS: &[&str] = &[$($tag),*];
                        let key: Option<String> = map.next_key()?;
                        if key.as_deref() != Some("kind") {
                            return Err(A::Error::missing_field("kind"));
                        }
                        let kind: String = map.next_value()?;
                        let rest = serde::de::value::MapAccessDeserializer::new(map);
                        match kind.as_str() {
                            $( $tag => <$params as serde::Deserialize>::deserialize(rest)
                                .map($name::$variant), )*
                            other => Err(A::Error::custom(format!(
                                "unknown kind `{other}`, expected one of {}",
                                KINDS.join(", ")
                            ))),
                        }
                    }
                }
                d.deserialize_map(V)
            }
        }

        impl $name {
            /// The `kind` tag of this value.
            pub fn kind(&self) -> &'static str {
                match self { $( $name::$variant(_) => $tag, )* }
            }

            /// Checks every field; errors name `{path}.{field}`.
            pub fn validate(&self, path: &str) -> $crate::FmResult<()> {
                match self {
                    $( $name::$variant(p) => $crate::schema::Params::validate(p, path), )*
                }
            }

            /// The kind at its defaults, or None for an unknown tag.
            pub fn default_of(kind: &str) -> Option<Self> {
                match kind {
                    $( $tag => Some($name::$variant(<$params>::default())), )*
                    _ => None,
                }
            }

            /// Every kind of this slot with its fields and defaults; a
            /// kind's doc is its own where the enum gives one (kinds that
            /// share a params struct), else its params struct's.
            pub fn catalog() -> Vec<$crate::schema::KindInfo<$name>> {
                vec![$(
                    $crate::schema::KindInfo {
                        kind: $tag,
                        doc: {
                            const OWN: &str = concat!($($vdoc, "\n",)*);
                            if OWN.is_empty() {
                                <$params as $crate::schema::Params>::DOC
                            } else {
                                OWN
                            }
                        },
                        fields: <$params as $crate::schema::Params>::FIELDS,
                        default: $name::$variant(<$params>::default()),
                    },
                )*]
            }
        }

        impl $crate::schema::Checked for $name {
            fn check(&self, name: &str, _: &$crate::schema::Rule) -> $crate::FmResult<()> {
                self.validate(name)
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn join_names_nested_parameters_as_users_write_them() {
        assert_eq!(join("", "g"), "g");
        assert_eq!(join("dead_zone", "g"), "dead_zone.g");
    }
}
