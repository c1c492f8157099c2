//! The generated observers do not allocate: a counting global allocator sees no allocation
//! in 20 000 steps of the bank and of each observer type (this thread only), nor of the
//! drift-free bank; their alarms are kept across a restart and decided without allocating.
//! A binary of its own: a program has one global allocator.

use lda_kernel::{Alarm, AlarmError, ObserverBank};
use lda_test_support::counting::{allocations, Counting};
use lda_test_support::generated::exact::servo;
use lda_test_support::trajectory::{self, sample};

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn steps_do_not_allocate() {
    let dt = 1.0 / 20_000.0;
    let (y, u, r) = sample(0.0);
    let mut bank = servo::Bank::new(0.0, &y, &u, &r);
    let mut d1 = servo::D1::new(0.0, &y, &u, &r);
    let mut d2 = servo::D2::new(0.0, &y, &u, &r);
    let mut d3 = servo::D3::new(0.0, &y, &u, &r);
    let mut finite = 0usize;
    let before = allocations();
    for k in 1..=20_000 {
        let (y, u, r) = sample(k as f64 * dt);
        let e = bank.step(&y, &u, &r, dt);
        let ([e1], [e2], [e3]) = (
            d1.step(&y, &u, &r, dt),
            d2.step(&y, &u, &r, dt),
            d3.step(&y, &u, &r, dt),
        );
        let single = [e1, e2, e3];
        finite += e
            .iter()
            .chain(&single)
            .filter(|e| e.additive.is_finite())
            .count();
        // The bank and the single observers are the same observers.
        assert_eq!(e, single, "at sample {k}");
    }
    let during = allocations() - before;
    assert_eq!(during, 0, "{during} allocations in 20 000 steps");
    assert_eq!(finite, 6 * 20_000, "every estimate is finite");
    assert_eq!(bank.state(0), d1.state(0));
    assert_eq!((bank.integral(2), bank.state(3)), (d3.integral(0), &[][..]));
    // The counter does count.
    let v = std::hint::black_box(vec![1u8; 16]);
    assert_eq!(allocations() - before, 1, "{}", v.len());
}

#[test]
fn the_generated_bank_keeps_its_alarms_and_decides_them_without_allocating() {
    let dt = 1.0 / 20_000.0;
    let (y, u, r) = sample(0.0);
    let mut bank = servo::Bank::new(0.0, &y, &u, &r);
    let mut d2 = servo::D2::new(0.0, &y, &u, &r);
    assert_eq!(bank.alarm(2), Some(Alarm::off()));
    assert_eq!(bank.alarm(3), None);
    assert_eq!(
        bank.set_alarm(3, Alarm::off()),
        Err(AlarmError::NoObserver {
            observer: 3,
            observers: 3
        })
    );
    // Thresholds the start transient of this trajectory crosses, one observer left off.
    let alarms = [Alarm::new(1e-6, 0.0), Alarm::new(1e-3, 0.0), Alarm::off()];
    for (i, a) in alarms.iter().enumerate() {
        assert_eq!(bank.set_alarm(i, *a), Ok(()));
    }
    assert_eq!(d2.set_alarm(0, alarms[1]), Ok(()));
    let x0 = [0.0; servo::NX];
    assert_eq!(
        ObserverBank::restart(&mut bank, 0.0, &y, &u, &r, &x0),
        Ok(())
    );
    assert_eq!(ObserverBank::restart(&mut d2, 0.0, &y, &u, &r, &x0), Ok(()));
    assert_eq!(bank.alarm(0), Some(alarms[0]), "kept by the restart");
    let mut raised = [0usize; 3];
    let before = allocations();
    for k in 1..=2000 {
        let (y, u, r) = sample(k as f64 * dt);
        let e = bank.step(&y, &u, &r, dt);
        let [e2] = d2.step(&y, &u, &r, dt);
        assert_eq!(e[1], e2, "the bank and D2 alone, at sample {k}");
        for i in 0..3 {
            // Armed from 0: the alarm is |d̂| > h at every sample.
            assert_eq!(
                e[i].alarm,
                alarms[i].decide(0.0, e[i].additive),
                "{i} at {k}"
            );
            raised[i] += usize::from(e[i].alarm);
        }
    }
    let during = allocations() - before;
    assert_eq!(during, 0, "{during} allocations in 2000 steps");
    assert!(raised[0] > 0 && raised[1] > 0, "{raised:?}");
    assert_eq!(raised[2], 0);
}

#[test]
fn the_generated_drift_free_bank_does_not_allocate() {
    use lda_test_support::generated::drift_free::servo;
    // The motor speed biased, so that the nuisance is not zero.
    let sample = |t: f64| {
        let (mut y, u, r) = trajectory::sample(t);
        y[1] += 0.01;
        (y, u, r)
    };
    let dt = 1.0 / 20_000.0;
    let (y, u, r) = sample(0.0);
    let mut bank = servo::Bank::new(0.0, &y, &u, &r);
    let before = allocations();
    let mut finite = 0;
    for k in 1..=20_000 {
        let (y, u, r) = sample(k as f64 * dt);
        finite += bank
            .step(&y, &u, &r, dt)
            .iter()
            .filter(|e| e.size.is_finite())
            .count();
    }
    let during = allocations() - before;
    assert_eq!(during, 0, "{during} allocations in 20 000 steps");
    assert_eq!(finite, 3 * 20_000);
    let v = std::hint::black_box(vec![1u8; 16]);
    assert_eq!(allocations() - before, 1, "{}", v.len());
}
