"""Every estimator used before it is fitted says so, naming the method to call first."""

import numpy as np
import pytest

from replicate.aam import AAM, AAMFitter, AAMTracker
from replicate.baselines import AR2, GaussianIID
from replicate.behaviour import VLMM, BehaviourModel, GroupModel
from replicate.errors import InputError, NotFittedError
from replicate.pca import PCA
from replicate.scene import PoseCoordinates


@pytest.mark.parametrize("use, call", [
    (lambda: AAM().n_params, r"fit\(images, shapes\)"),
    (lambda: AAM().texture(np.zeros(3)), r"fit\(images, shapes\)"),
    (lambda: AAM().model_shape(np.zeros(3)), r"fit\(images, shapes\)"),
    (lambda: AAMFitter(AAM()).search(np.zeros((4, 4), np.float32), np.zeros(3), np.eye(2, 3)),
     r"train\(images, shapes\)"),
    (lambda: AAMTracker(AAMFitter(AAM()), threshold=1.0), r"train\(images, shapes\)"),
    (lambda: BehaviourModel().sample(10), r"fit\(Y, fps\)"),
    (lambda: BehaviourModel().save("never-written"), r"fit\(Y, fps\)"),
    (lambda: GroupModel().sample(), r"fit\(X\)"),
    (lambda: VLMM().next_label([]), r"fit\(labels\)"),
    (lambda: PCA().transform(np.zeros((2, 3))), r"fit\(X\)"),
    (lambda: AR2().sample(10), r"fit\(Y, fps\)"),
    (lambda: GaussianIID().sample(10), r"fit\(Y, fps\)"),
    (lambda: PoseCoordinates().transform(np.tile(np.eye(2, 3), (3, 1, 1))), r"fit\(T, Y\)"),
])
def test_an_unfitted_estimator_names_the_method_to_call(use, call):
    with pytest.raises(NotFittedError, match=f"not fitted yet.*call {call} first") as info:
        use()
    # a mistake of the calling code, not bad input: the command shows its traceback
    assert isinstance(info.value, ValueError) and isinstance(info.value, AttributeError)
    assert not isinstance(info.value, InputError)


def test_a_missing_attribute_that_fitting_does_not_set_is_a_plain_attribute_error():
    with pytest.raises(AttributeError) as info:
        PCA().no_such_thing
    assert not isinstance(info.value, NotFittedError)
    assert not hasattr(PCA(), "components_") and hasattr(PCA().fit(np.eye(3)), "components_")
