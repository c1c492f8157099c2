//! The observer banks a run steps: any [`ObserverBank`] of `f64` (the generic
//! [`RuntimeBank`](crate::observer::RuntimeBank), or a bank `lda-macros` generated), each
//! labelled with the variant it runs.

use crate::observer::Variant;
use lda_kernel::{Bank, Buffer, Frame, ObserverBank, Observers};

/// A bank of `f64` observers behind the kernel's interface.
pub type DynBank = Box<dyn ObserverBank<Real = f64> + Send>;

/// One bank of a run and the variant its observers are.
pub struct VariantBank {
    /// Exact (with the Φ̇x correction) or frozen.
    pub variant: Variant,
    /// The observers.
    pub bank: DynBank,
}

impl VariantBank {
    /// Label `bank` as `variant`.
    pub fn new(variant: Variant, bank: impl ObserverBank<Real = f64> + Send + 'static) -> Self {
        VariantBank {
            variant,
            bank: Box::new(bank),
        }
    }
}

/// A generated bank of the observers `O` (a `Cores` emitted by `observers!`) as `variant`,
/// at rest until restarted on a run's first sample.
///
/// ```ignore
/// let bank = lda_runtime::bank::generated::<servo::Cores>(Variant::Exact);
/// ```
pub fn generated<O: Observers<f64> + Send + 'static>(variant: Variant) -> VariantBank
where
    Bank<f64, O>: Send,
{
    type Fr<O> = <O as Observers<f64>>::Frame;
    let bank: Bank<f64, O> = Bank::with_state(
        0.0,
        &Buffer::filled(0.0, 0),
        &<Fr<O> as Frame<f64>>::Controls::filled(0.0, 0),
        &<Fr<O> as Frame<f64>>::Signals::filled(0.0, 0),
        &<Fr<O> as Frame<f64>>::States::filled(0.0, 0),
    );
    VariantBank::new(variant, bank)
}
