//! A node's ports by name: [`ports!`](crate::ports) declares the fixed ones once, in their
//! order, and gives each a typed handle ([`In`], [`Out`]) that a step reads and writes
//! through ([`StepIo::read`](crate::StepIo::read), [`StepIo::write`](crate::StepIo::write)).
//! A port's place in the list comes from the declaration, so reordering it rewires
//! nothing, and a handle of the wrong message type does not compile.

use std::marker::PhantomData;
use supple_msgs::Message;

/// Input port `index` of a node, carrying `T`.
pub struct In<T> {
    index: usize,
    _t: PhantomData<fn() -> T>,
}

/// Output port `index` of a node, carrying `T`.
pub struct Out<T> {
    index: usize,
    _t: PhantomData<fn() -> T>,
}

macro_rules! handle {
    ($h:ident) => {
        impl<T: Message> $h<T> {
            /// The handle of the port at `index` ([`ports!`](crate::ports) makes these).
            pub const fn at(index: usize) -> Self {
                $h { index, _t: PhantomData }
            }
            /// Its place in the node's list.
            pub const fn index(&self) -> usize {
                self.index
            }
        }
        impl<T> Clone for $h<T> {
            fn clone(&self) -> Self {
                *self
            }
        }
        impl<T> Copy for $h<T> {}
    };
}
handle!(In);
handle!(Out);

/// Declares a node's fixed ports in their order: a module `input` and a module `output`
/// of typed handles named as the ports (and `COUNT`, how many), and `fn declared_ports()
/// -> Ports` with the list (a node with ports made from its parameters appends those
/// after the fixed ones, from index `input::COUNT` on).
///
/// ```ignore
/// supple_plugin_api::ports! {
///     inputs {
///         pose: PoseStamped => "the tool's pose, base frame";
///         push: WrenchStamped, optional => "a person's push";
///     }
///     outputs {
///         cmd: Impedance => "stiffness, damping and force";
///     }
/// }
/// // in step: io.read(input::pose), io.write(output::cmd)?
/// ```
#[macro_export]
macro_rules! ports {
    (
        inputs { $($i:ident : $it:ident $(, $iopt:ident)? => $idoc:expr;)* }
        outputs { $($o:ident : $ot:ident => $odoc:expr;)* }
    ) => {
        /// The node's inputs by name (the handles of [`declared_ports`]'s list).
        #[allow(non_upper_case_globals, dead_code)]
        pub(crate) mod input {
            $crate::__port_handles!(In; 0usize; $($i : $it),*);
        }
        /// The node's outputs by name (the handles of [`declared_ports`]'s list).
        #[allow(non_upper_case_globals, dead_code)]
        pub(crate) mod output {
            $crate::__port_handles!(Out; 0usize; $($o : $ot),*);
        }
        /// The node's fixed ports, in the order of their handles.
        pub(crate) fn declared_ports() -> $crate::Ports {
            $crate::Ports {
                inputs: vec![$($crate::Port {
                    name: stringify!($i).into(),
                    ty: $crate::msgs::MsgType::$it,
                    doc: ::std::string::String::from($idoc),
                    optional: $crate::__port_optional!($($iopt)?),
                }),*],
                outputs: vec![$($crate::Port::new(stringify!($o), $crate::msgs::MsgType::$ot, &$odoc)),*],
            }
        }
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __port_handles {
    ($k:ident; $n:expr; ) => {
        /// How many ports are declared (ports made from the parameters come after).
        pub const COUNT: usize = $n;
    };
    ($k:ident; $n:expr; $name:ident : $t:ident $(, $rn:ident : $rt:ident)*) => {
        pub const $name: $crate::$k<$crate::msgs::$t> = $crate::$k::at($n);
        $crate::__port_handles!($k; $n + 1; $($rn : $rt),*);
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __port_optional {
    () => {
        false
    };
    (optional) => {
        true
    };
}
